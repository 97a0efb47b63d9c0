//! The scripted executor (the paper's heuristic motion planner): runs a plan's primitives in
//! order, one control step at a time, and ends each subgoal segment on the step after which its
//! motion is done and the simulator judges the subgoal complete.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sadp_core::{Action, CoreError, LabelSet, Observation, Plan, Pose, Primitive, Segment};

use super::motion::{Jitter, Waypoint, waypoints};
use sadp_robot::DemoScene;

/// Gripper pointing straight down (180° about x), quaternion xyzw.
const DOWN: [f64; 4] = [1.0, 0.0, 0.0, 0.0];
/// A waypoint counts as reached within this distance (metres).
const REACHED: f64 = 0.004;
/// Steps the commanded pose is held at each waypoint, for the arm to settle on it.
const SETTLE: u32 = 2;
/// Steps the last subgoal waits, once complete, for the task predicate.
const SETTLE_STEPS: u32 = 15;

/// Executor settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExecutorConfig {
    /// Steps after which an unfinished subgoal fails the demonstration.
    pub max_steps_per_subgoal: u32,
    /// Nominal TCP speed, metres per control step (randomised by ±20 % per episode).
    pub step_length: f64,
    /// Seed of the randomisation (approach offsets, speed, clearance).
    pub seed: u64,
}

impl Default for ExecutorConfig {
    fn default() -> Self {
        Self {
            max_steps_per_subgoal: 80,
            step_length: 0.02,
            seed: 0,
        }
    }
}

/// One executed control step: what was observed, the action applied, the active subgoal.
#[derive(Debug, Clone, PartialEq)]
pub struct DemoStep {
    pub observation: Observation,
    pub action: Action,
    pub subgoal_index: u32,
}

/// The outcome of executing a plan.
#[derive(Debug, Clone, PartialEq)]
pub struct Demonstration {
    pub steps: Vec<DemoStep>,
    /// Last step of each completed subgoal segment, in plan order.
    pub segment_ends: Vec<u32>,
    /// The simulator's task-success predicate after the last step.
    pub success: bool,
    /// Why the demonstration stopped early, if it did (a subgoal over its step limit, …).
    pub failure: Option<String>,
}

impl Demonstration {
    /// The label set of the segments (one per subgoal). Fails for an incomplete demonstration.
    pub fn labels(&self, plan: &Plan) -> Result<LabelSet, CoreError> {
        let mut first = 0;
        let segments = self
            .segment_ends
            .iter()
            .zip(&plan.subgoals)
            .map(|(&last, s)| {
                let seg = Segment::new(s.text.clone(), first, last);
                first = last + 1;
                seg
            })
            .collect();
        LabelSet::new(self.steps.len() as u32, segments)
    }
}

/// Runs `plan` in `scene` from its current state. Scene errors (an unknown object, a refused
/// action) are returned as `Err`; a subgoal that does not complete within its step limit gives a
/// demonstration with `failure` set and `success` false.
pub fn execute(
    scene: &mut dyn DemoScene,
    plan: &Plan,
    config: &ExecutorConfig,
) -> Result<Demonstration, String> {
    let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
    let jitter = Jitter {
        offset: [rng.random_range(-0.01..0.01), rng.random_range(-0.01..0.01)],
        clearance: rng.random_range(0.10..0.14),
    };
    let speed = config.step_length * rng.random_range(0.8..1.2);
    let mut steps = Vec::new();
    let mut segment_ends = Vec::new();
    let mut obs = scene.observe()?;
    let mut held: Option<String> = None;
    let last = plan.subgoals.len().saturating_sub(1);
    for (index, subgoal) in plan.subgoals.iter().enumerate() {
        let tcp = obs.proprio.tcp.position;
        let mut gripper = obs.proprio.gripper.clamp(0.0, 1.0);
        let held_box = held.as_deref().and_then(|h| scene.object_aabb(h));
        let path = waypoints(plan, index, scene, tcp, held_box, jitter)?;
        let mut cursor = Cursor {
            path,
            next: 0,
            dwell: 0,
            position: tcp,
        };
        let mut used = 0;
        let mut complete = false;
        loop {
            if used >= config.max_steps_per_subgoal {
                return Ok(Demonstration {
                    steps,
                    segment_ends,
                    success: false,
                    failure: Some(format!(
                        "subgoal {index} ({:?}, {} {}) not complete after {} steps",
                        subgoal.text,
                        subgoal.primitive,
                        subgoal.target,
                        config.max_steps_per_subgoal
                    )),
                });
            }
            let (position, g) = cursor.advance(speed, gripper);
            gripper = g;
            let tcp = Pose::new(position, DOWN).map_err(|e| e.to_string())?;
            let action = Action::new(tcp, gripper).map_err(|e| e.to_string())?;
            scene.apply(&action)?;
            steps.push(DemoStep {
                observation: obs,
                action,
                subgoal_index: index as u32,
            });
            used += 1;
            obs = scene.observe()?;
            // Complete once the motion is done and the simulator judges the subgoal complete
            // (a predicate that holds early, e.g. a retreat already clear of its target, does
            // not cut the motion short).
            complete = complete || (cursor.done() && scene.primitive_complete(subgoal));
            // The last segment also lets the scene settle (a dropped object landing) until the
            // task predicate holds, within its step limit.
            if complete && (index < last || succeeded(scene)? || cursor.done_for(SETTLE_STEPS)) {
                segment_ends.push(steps.len() as u32 - 1);
                break;
            }
        }
        match subgoal.primitive {
            Primitive::Grasp => held = Some(subgoal.target.clone()),
            Primitive::Release => held = None,
            _ => {}
        }
    }
    let success = succeeded(scene)?;
    Ok(Demonstration {
        steps,
        segment_ends,
        success,
        failure: (!success)
            .then(|| "every subgoal completed but the task predicate is false".into()),
    })
}

/// Progress along a subgoal's waypoints.
struct Cursor {
    path: Vec<Waypoint>,
    next: usize,
    dwell: u32,
    position: [f64; 3],
}

impl Cursor {
    /// The commanded position and gripper of the next step (holds the last waypoint when done).
    fn advance(&mut self, speed: f64, gripper: f64) -> ([f64; 3], f64) {
        let Some(wp) = self.path.get(self.next).copied() else {
            self.dwell += 1;
            return (
                self.position,
                self.path.last().map_or(gripper, |w| w.gripper),
            );
        };
        let d: [f64; 3] = std::array::from_fn(|i| wp.position[i] - self.position[i]);
        let dist = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        if dist > REACHED {
            let s = (speed / dist).min(1.0);
            for (p, v) in self.position.iter_mut().zip(d) {
                *p += v * s;
            }
            return (self.position, wp.gripper);
        }
        self.position = wp.position;
        if self.dwell < wp.dwell.max(SETTLE) {
            self.dwell += 1;
            return (self.position, wp.gripper);
        }
        self.dwell = 0;
        self.next += 1;
        (self.position, wp.gripper)
    }

    /// Whether every waypoint has been reached and held.
    fn done(&self) -> bool {
        self.next >= self.path.len()
    }

    /// Whether every waypoint is done and the last one has been held `steps` more steps.
    fn done_for(&self, steps: u32) -> bool {
        self.next >= self.path.len() && self.dwell >= steps
    }
}

/// The scene's judge on the whole task (a judge that cannot tell counts as not yet).
fn succeeded(scene: &mut dyn DemoScene) -> Result<bool, String> {
    Ok(scene
        .task_success()
        .map_err(|e| e.to_string())?
        .unwrap_or(false))
}
