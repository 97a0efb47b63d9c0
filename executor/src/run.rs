//! The scripted executor (the paper's heuristic motion planner): runs a plan's primitives in
//! order, one control step at a time, and ends each subgoal segment on the step after which its
//! motion is done and the simulator judges the subgoal complete.
//!
//! Two data rules make the demonstrations learnable (docs/FORMATS.md, "Demonstration rules"):
//! - a settle step that changes nothing — the same command as the last recorded frame and an
//!   observation equal to it — is applied to the scene but not recorded, so a segment ends on the
//!   last frame that still differs from the one before it; the continuation label 0 on that frame
//!   is then observable (a run of n identical frames labelled 1…1 0 is not: the best a model can
//!   do there is (n−1)/n);
//! - TCP quaternions stay in one hemisphere (`sadp_core::rotation::canonical_quaternion`).
//!
//! [`Demonstration::check`] verifies both; [`execute`] refuses (fails) a demonstration that breaks
//! them, so `generate` never keeps one.
//!
//! Corrective demonstrations (DART, Laskey et al. 2017): with `ExecutorConfig::perturbation` > 0,
//! each step that travels towards a waypoint with nothing held applies its command displaced by a
//! random offset (uniform per axis, at most that many metres), while the frame records the
//! undisplaced command. The next frame then observes the TCP off the scripted path and its action
//! leads back to it, so a relative action (row 0 from the observed TCP) teaches the correction a
//! policy needs once its own steps drift. Dwell steps (the gripper closing, settle) and steps that
//! carry an object are never displaced.
//!
//! Hesitations (`ExecutorConfig::hesitation` > 0): each such travel step stops the arm with that
//! probability — the command holds the observed TCP, the frame records the scripted step, and the
//! step is taken again next time. The next frame then observes an arm that was moving and has
//! stopped mid-segment (label 1) and a command that goes on, the same two frames a segment's end
//! shows (arm at rest after motion, label 0) except for the scene: a policy that stalls is taught
//! to go on, and its continuation head to look at the scene, not at the arm's velocity.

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
/// Steps the last subgoal waits, once complete, for the task predicate (eval lets a finished
/// plan's scene settle as long before it judges).
pub const SETTLE_STEPS: u32 = 15;
/// Two frames whose every proprio value (rad, rad/s, m, opening) and target point (m) differ by
/// less than this, under the same command, are the same frame.
pub(crate) const SAME_FRAME: f64 = 1e-5;

/// Executor settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExecutorConfig {
    /// Steps after which an unfinished subgoal fails the demonstration.
    pub max_steps_per_subgoal: u32,
    /// Nominal TCP speed, metres per control step (randomised by ±20 % per episode).
    pub step_length: f64,
    /// Seed of the randomisation (approach offsets, speed, clearance, perturbations).
    pub seed: u64,
    /// Largest displacement (metres, per axis) of an applied travel command from the recorded
    /// one; 0 records the scripted path exactly (see the module docs).
    pub perturbation: f64,
    /// Probability that a travel step with nothing held stops the arm for one step (see the
    /// module docs); 0: never.
    pub hesitation: f64,
}

impl Default for ExecutorConfig {
    fn default() -> Self {
        Self {
            max_steps_per_subgoal: 80,
            step_length: 0.02,
            seed: 0,
            perturbation: 0.0,
            hesitation: 0.0,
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
    execute_from(scene, plan, 0, None, config)
}

/// Runs `plan` from subgoal `from` on, in `scene` as it is now, with `held` the object the
/// gripper holds (if any) — a scripted operator finishing a task a policy started (the stand-in
/// for a person taking over; `sadp-tui eval --take-over scripted`). The steps' `subgoal_index`
/// and `segment_ends` are those of subgoals `from..`, so `Demonstration::labels` is for
/// `from == 0` only; `check` applies to any.
pub fn execute_from(
    scene: &mut dyn DemoScene,
    plan: &Plan,
    from: usize,
    held: Option<&str>,
    config: &ExecutorConfig,
) -> Result<Demonstration, String> {
    if from >= plan.subgoals.len() {
        return Err(format!(
            "no subgoal {from} to start from: the plan has {}",
            plan.subgoals.len()
        ));
    }
    let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
    let jitter = Jitter {
        offset: [rng.random_range(-0.01..0.01), rng.random_range(-0.01..0.01)],
        clearance: rng.random_range(0.10..0.14),
    };
    let speed = config.step_length * rng.random_range(0.8..1.2);
    // Its own stream, so the scripted path of a seed does not depend on the perturbation.
    let mut displace = ChaCha8Rng::seed_from_u64(config.seed ^ 0x5eed_da27);
    let perturbation = config.perturbation.max(0.0);
    let mut hesitate = ChaCha8Rng::seed_from_u64(config.seed ^ 0x4e51_7a7e);
    let hesitation = config.hesitation.clamp(0.0, 1.0);
    let mut steps = Vec::new();
    let mut segment_ends = Vec::new();
    let mut obs = scene.observe()?;
    let mut held: Option<String> = held.map(str::to_owned);
    let last = plan.subgoals.len().saturating_sub(1);
    for (index, subgoal) in plan.subgoals.iter().enumerate().skip(from) {
        scene.begin_subgoal(index);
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
            let before = cursor.clone();
            let (position, g, travelling) = cursor.advance(speed, gripper);
            gripper = g;
            let action = tool_down(position, gripper)?;
            let free_travel = travelling && held.is_none();
            if hesitation > 0.0 && free_travel && hesitate.random_bool(hesitation) {
                // The arm stops here; the frame records the scripted step, taken again next.
                scene.apply(&tool_down(obs.proprio.tcp.position, gripper)?)?;
                cursor = before;
            } else if perturbation > 0.0 && free_travel {
                let displaced: [f64; 3] = std::array::from_fn(|i| {
                    position[i] + displace.random_range(-perturbation..=perturbation)
                });
                scene.apply(&tool_down(displaced, gripper)?)?;
            } else {
                scene.apply(&action)?;
            }
            // The first step of a segment is always recorded (the segment is never empty).
            let first_of_segment = steps
                .last()
                .is_none_or(|s: &DemoStep| s.subgoal_index != index as u32);
            if first_of_segment || !steps.last().is_some_and(|s| same_frame(s, &obs, &action)) {
                steps.push(DemoStep {
                    observation: obs,
                    action,
                    subgoal_index: index as u32,
                });
            }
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
    let mut demo = Demonstration {
        steps,
        segment_ends,
        success,
        failure: (!success)
            .then(|| "every subgoal completed but the task predicate is false".into()),
    };
    if demo.success
        && let Err(broken) = demo.check()
    {
        demo.success = false;
        demo.failure = Some(format!("breaks the demonstration rules: {broken}"));
    }
    Ok(demo)
}

/// The command of a TCP position with the gripper pointing down.
fn tool_down(position: [f64; 3], gripper: f64) -> Result<Action, String> {
    let tcp = Pose::new(position, DOWN).map_err(|e| e.to_string())?;
    Action::new(tcp, gripper).map_err(|e| e.to_string())
}

/// Whether `obs` under `action` repeats the recorded frame `last` (nothing observable changed).
fn same_frame(last: &DemoStep, obs: &Observation, action: &Action) -> bool {
    if last.action != *action || last.observation.target_points.len() != obs.target_points.len() {
        return false;
    }
    let (a, b) = (&last.observation.proprio, &obs.proprio);
    let close = |x: f64, y: f64| (x - y).abs() < SAME_FRAME;
    let pa = a.tcp.to_array();
    let pb = b.tcp.to_array();
    a.joint_positions
        .iter()
        .zip(&b.joint_positions)
        .all(|(x, y)| close(*x, *y))
        && a.joint_velocities
            .iter()
            .zip(&b.joint_velocities)
            .all(|(x, y)| close(*x, *y))
        && pa.iter().zip(&pb).all(|(x, y)| close(*x, *y))
        && close(a.gripper, b.gripper)
        && last
            .observation
            .target_points
            .iter()
            .zip(&obs.target_points)
            .all(|(p, q)| {
                p.iter()
                    .zip(q)
                    .all(|(x, y)| close(f64::from(*x), f64::from(*y)))
            })
}

fn quaternion_dot(a: [f64; 4], b: [f64; 4]) -> f64 {
    a.iter().zip(&b).map(|(x, y)| x * y).sum()
}

impl Demonstration {
    /// Checks the demonstration rules: no two consecutive frames of a segment are the same frame,
    /// every segment ends on a frame that differs from the one before it, and no TCP quaternion
    /// (observed or commanded) changes hemisphere between consecutive frames. The error names
    /// the first frame that breaks a rule.
    pub fn check(&self) -> Result<(), String> {
        for (k, pair) in self.steps.windows(2).enumerate() {
            let (prev, next) = (&pair[0], &pair[1]);
            let frame = k + 1;
            if prev.subgoal_index == next.subgoal_index
                && same_frame(prev, &next.observation, &next.action)
            {
                return Err(format!(
                    "frame {frame} repeats frame {k} (same command, nothing observable changed)"
                ));
            }
            let observed = quaternion_dot(
                prev.observation.proprio.tcp.orientation,
                next.observation.proprio.tcp.orientation,
            );
            let commanded =
                quaternion_dot(prev.action.tcp.orientation, next.action.tcp.orientation);
            if observed < 0.0 || commanded < 0.0 {
                let which = if observed < 0.0 {
                    "observed"
                } else {
                    "commanded"
                };
                return Err(format!(
                    "frame {frame}: the {which} TCP quaternion changes sign (dot {:.3} with frame {k})",
                    observed.min(commanded)
                ));
            }
        }
        let mut first = 0usize;
        for &end in &self.segment_ends {
            let end = end as usize;
            if end >= self.steps.len() || end < first {
                return Err(format!(
                    "segment end {end} is outside frames {first}..{}",
                    self.steps.len()
                ));
            }
            first = end + 1;
        }
        Ok(())
    }
}

/// Progress along a subgoal's waypoints.
#[derive(Clone)]
struct Cursor {
    path: Vec<Waypoint>,
    next: usize,
    dwell: u32,
    position: [f64; 3],
}

impl Cursor {
    /// The commanded position and gripper of the next step (holds the last waypoint when done),
    /// and whether the step travels towards a waypoint (not a dwell).
    fn advance(&mut self, speed: f64, gripper: f64) -> ([f64; 3], f64, bool) {
        let Some(wp) = self.path.get(self.next).copied() else {
            self.dwell += 1;
            return (
                self.position,
                self.path.last().map_or(gripper, |w| w.gripper),
                false,
            );
        };
        let d: [f64; 3] = std::array::from_fn(|i| wp.position[i] - self.position[i]);
        let dist = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        if dist > REACHED {
            let s = (speed / dist).min(1.0);
            for (p, v) in self.position.iter_mut().zip(d) {
                *p += v * s;
            }
            return (self.position, wp.gripper, true);
        }
        self.position = wp.position;
        if self.dwell < wp.dwell.max(SETTLE) {
            self.dwell += 1;
            return (self.position, wp.gripper, false);
        }
        self.dwell = 0;
        self.next += 1;
        (self.position, wp.gripper, false)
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

#[cfg(test)]
mod tests {
    use super::*;
    use sadp_core::Proprio;

    fn step(x: f64, q: [f64; 4], subgoal: u32) -> DemoStep {
        let tcp = Pose::new([x, 0.0, 0.3], q).unwrap();
        DemoStep {
            observation: Observation {
                t: 0.0,
                proprio: Proprio {
                    joint_positions: [0.0; 6],
                    joint_velocities: [0.0; 6],
                    tcp,
                    gripper: 1.0,
                },
                target_points: vec![[0.5, 0.0, 0.0]],
                rgb: None,
                depth: None,
            },
            action: Action::new(tcp, 1.0).unwrap(),
            subgoal_index: subgoal,
        }
    }

    fn demo(steps: Vec<DemoStep>) -> Demonstration {
        let n = steps.len() as u32;
        Demonstration {
            steps,
            segment_ends: vec![n - 1],
            success: true,
            failure: None,
        }
    }

    #[test]
    fn check_refuses_a_repeated_frame_and_a_quaternion_flip() {
        let ok = demo(vec![step(0.40, DOWN, 0), step(0.42, DOWN, 0)]);
        assert_eq!(ok.check(), Ok(()));
        let repeated = demo(vec![
            step(0.40, DOWN, 0),
            step(0.42, DOWN, 0),
            step(0.42, DOWN, 0),
        ]);
        let err = repeated.check().unwrap_err();
        assert!(err.contains("frame 2 repeats frame 1"), "{err}");
        // The same rotation with the other sign (what a w >= 0 rule did at w ≈ 0).
        let flipped = demo(vec![
            step(0.40, DOWN, 0),
            step(0.42, [-1.0, 0.0, 0.0, 1e-9], 0),
        ]);
        let err = flipped.check().unwrap_err();
        assert!(
            err.contains("frame 1") && err.contains("changes sign"),
            "{err}"
        );
        // The same frame across a segment boundary is fine (the subgoal input differs).
        let mut across = demo(vec![step(0.40, DOWN, 0), step(0.40, DOWN, 1)]);
        across.segment_ends = vec![0, 1];
        assert_eq!(across.check(), Ok(()));
    }
}
