//! The scripted executor (the paper's heuristic motion planner): runs a plan's primitives in
//! order, one control step at a time, and ends each subgoal segment on the step after which the
//! simulator judges the subgoal complete.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sadp_core::{Action, CoreError, LabelSet, Observation, Plan, Pose, Segment};

use super::motion::{Jitter, Waypoint, waypoints};
use super::scene::DemoScene;

/// Gripper pointing straight down (180° about x), quaternion xyzw.
const DOWN: [f64; 4] = [1.0, 0.0, 0.0, 0.0];
/// A waypoint counts as reached within this distance (metres).
const REACHED: f64 = 0.004;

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
        Self { max_steps_per_subgoal: 80, step_length: 0.02, seed: 0 }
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
    for (index, subgoal) in plan.subgoals.iter().enumerate() {
        let tcp = obs.proprio.tcp.position;
        let mut gripper = obs.proprio.gripper.clamp(0.0, 1.0);
        let path = waypoints(plan, index, scene, tcp, gripper, jitter)?;
        let mut cursor = Cursor { path, next: 0, dwell: 0, position: tcp };
        let mut used = 0;
        loop {
            if used >= config.max_steps_per_subgoal {
                return Ok(Demonstration {
                    steps,
                    segment_ends,
                    success: false,
                    failure: Some(format!(
                        "subgoal {index} ({:?}, {} {}) not complete after {} steps",
                        subgoal.text, subgoal.primitive, subgoal.target, config.max_steps_per_subgoal
                    )),
                });
            }
            let (position, g) = cursor.advance(speed, gripper);
            gripper = g;
            let tcp = Pose::new(position, DOWN).map_err(|e| e.to_string())?;
            let action = Action::new(tcp, gripper).map_err(|e| e.to_string())?;
            scene.apply(&action)?;
            steps.push(DemoStep { observation: obs, action, subgoal_index: index as u32 });
            used += 1;
            obs = scene.observe()?;
            if scene.primitive_complete(subgoal) {
                segment_ends.push(steps.len() as u32 - 1);
                break;
            }
        }
    }
    let success = scene.task_success();
    Ok(Demonstration {
        steps,
        segment_ends,
        success,
        failure: (!success).then(|| "every subgoal completed but the task predicate is false".into()),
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
            return (self.position, gripper);
        };
        let d: Vec<f64> = (0..3).map(|i| wp.position[i] - self.position[i]).collect();
        let dist = d.iter().map(|v| v * v).sum::<f64>().sqrt();
        if dist > REACHED {
            let s = (speed / dist).min(1.0);
            for (i, v) in d.iter().enumerate() {
                self.position[i] += v * s;
            }
            return (self.position, gripper_during_motion(gripper, wp.gripper));
        }
        self.position = wp.position;
        if self.dwell < wp.dwell {
            self.dwell += 1;
            return (self.position, wp.gripper);
        }
        self.dwell = 0;
        self.next += 1;
        (self.position, wp.gripper)
    }
}

/// While moving to a waypoint the gripper keeps its state unless the waypoint opens it (never
/// close while travelling: closing happens on arrival).
fn gripper_during_motion(current: f64, target: f64) -> f64 {
    if target > current { target } else { current }
}
