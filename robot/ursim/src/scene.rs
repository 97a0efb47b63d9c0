//! The world the emulated arm acts in. With a scene embedded (the simulator's, through
//! [`RobotScene`]), `sadp-ursim` is a UR5e stand-in for a whole SADP rollout: the scene follows the
//! arm's joints and gripper, observations take their target points from it through the same
//! [`TargetPointSource`] interface a RealSense adapter implements, a reset re-arranges it (as an
//! operator re-arranges a real table) and names the joints the arm must start from, and the
//! simulator's predicate judges the task.
//!
//! Frames: the scene's base frame is the controller's base frame (standard-DH frame 0, the frame
//! of `actual_TCP_pose`), and its TCP is the emulator's TCP (the same tool offset), so a pose means
//! the same thing to the client, the emulated arm and the embedded world.

use std::sync::Arc;

use sadp_core::Action;

use sadp_robot::kinematics::{Transform, Ur5eKinematics};
use sadp_robot::{DemoScene, Robot, RobotError, SceneSpec, SuccessJudge, TargetPointSource};
use sadp_sim::{SimConfig, SimRobot};

use super::{Shared, lock};

/// Scene steps happen every this many seconds of emulated time (one simulator substep).
pub const SCENE_PERIOD: f64 = 0.01;
/// After a reset the scene waits (frozen) until every joint is this close (rad) to the start.
const ARRIVED: f64 = 1e-3;

/// A world driven by the emulated arm.
pub trait EmulatedScene: Send + std::fmt::Debug {
    /// Advances the world by `dt` with the arm at joints `q` and the gripper at `gripper_opening`
    /// (0 closed … 1 open).
    fn step(&mut self, q: &[f64; 6], gripper_opening: f64, dt: f64);
    /// Points of the named objects in the robot base frame (metres), as a camera sees them now.
    fn target_points(&mut self, objects: &[String]) -> Result<Vec<[f32; 3]>, RobotError>;
    /// Re-arranges the world for `scene` and returns the joint positions the arm must start from.
    /// The default is a fixed world (like a real table in front of a camera): nothing changes and
    /// there is no start pose (`None`: the client goes to its own home joints).
    fn reset(&mut self, _scene: SceneSpec) -> Result<Option<[f64; 6]>, RobotError> {
        Ok(None)
    }
    /// The scene's gripper opening (0 closed … 1 open) as its fingers are now, when it models
    /// them (`None`, the default: the emulator's own fingers are reported).
    fn gripper_opening(&mut self) -> Option<f64> {
        None
    }
    /// The scene's task judge, when it has one (`None`, the default: a fixed world has none).
    fn judge(&mut self) -> Option<&mut dyn SuccessJudge> {
        None
    }
    /// Privileged access to the scene's geometry and subgoal predicates, as the scripted
    /// executor and the oracle use them (`None`, the default: a real table offers none).
    fn demo_scene(&mut self) -> Option<&mut dyn DemoScene> {
        None
    }
}

/// Any [`Robot`] (the simulator's `SimRobot`) as the emulator's world: every `period` of emulated
/// time its arm is sent to the emulated arm's TCP pose (so its objects react to the emulated
/// arm), its observations give the target points, its `reset` re-arranges the world, and an
/// optional judge says whether the task is achieved.
pub struct RobotScene<R> {
    robot: R,
    kin: Ur5eKinematics,
    period: f64,
    since: f64,
    last_error: Option<String>,
    judged: bool,
}

impl<R> std::fmt::Debug for RobotScene<R> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RobotScene")
            .field("kin", &self.kin)
            .field("period", &self.period)
            .field("last_error", &self.last_error)
            .field("judged", &self.judged)
            .finish_non_exhaustive()
    }
}

impl<R: Robot> RobotScene<R> {
    /// Wraps `robot`; `kin` must be the emulator's kinematics (same TCP offset as the robot's).
    pub fn new(robot: R, kin: Ur5eKinematics, period: f64) -> Self {
        Self {
            robot,
            kin,
            period: period.max(super::state::CYCLE),
            since: 0.0,
            last_error: None,
            judged: false,
        }
    }

    /// The kinematics the emulator must run for poses to agree (its TCP offset included).
    pub fn kinematics(&self) -> Ur5eKinematics {
        self.kin
    }

    /// The wrapped robot (e.g. to judge task success in the simulator).
    pub fn inner(&self) -> &R {
        &self.robot
    }

    /// The last error the wrapped robot returned while following the arm.
    pub fn last_error(&self) -> Option<&str> {
        self.last_error.as_deref()
    }
}

impl<R: Robot + SuccessJudge> RobotScene<R> {
    /// Judges task success with the wrapped robot's own [`SuccessJudge`] (the simulator's task
    /// predicate).
    pub fn judged(mut self) -> Self {
        self.judged = true;
        self
    }
}

impl RobotScene<SimRobot> {
    /// The simulator's world for `scene`, stepped one 10 ms physics substep per scene step and
    /// judged by the simulator's task predicate, with the joints the arm starts from (the
    /// simulator's home: TCP at (0.4, 0, 0.3), gripper down). Start the emulator with
    /// [`RobotScene::kinematics`]'s tool offset and these joints.
    pub fn simulator(scene: SceneSpec) -> Result<(Self, [f64; 6]), RobotError> {
        let config = SimConfig {
            substeps: 1,
            ..SimConfig::default()
        };
        let mut sim = SimRobot::new(config);
        let start = sim.reset(scene)?.proprio.joint_positions;
        let kin = Ur5eKinematics::new().with_tool(Transform::from_translation([
            0.0,
            0.0,
            config.tool_length,
        ]));
        let scene = Self::new(sim, kin, SCENE_PERIOD).judged();
        Ok((scene, start))
    }
}

impl<R: Robot + DemoScene> SuccessJudge for RobotScene<R> {
    fn task_success(&mut self) -> Result<Option<bool>, RobotError> {
        if self.judged {
            self.robot.task_success()
        } else {
            Ok(None)
        }
    }
}

impl<R: Robot + DemoScene> EmulatedScene for RobotScene<R> {
    fn step(&mut self, q: &[f64; 6], gripper_opening: f64, dt: f64) {
        self.since += dt;
        if self.since + 1e-9 < self.period {
            return;
        }
        self.since = 0.0;
        let tcp = self.kin.forward(q).to_pose();
        let result = Action::new(tcp, gripper_opening.clamp(0.0, 1.0))
            .map_err(|e| RobotError::InvalidAction(e.to_string()))
            .and_then(|a| Robot::apply(&mut self.robot, &a));
        self.last_error = result.err().map(|e| e.to_string());
    }

    fn target_points(&mut self, objects: &[String]) -> Result<Vec<[f32; 3]>, RobotError> {
        self.robot.set_target_objects(objects)?;
        Ok(Robot::observe(&mut self.robot)?.target_points)
    }

    fn reset(&mut self, scene: SceneSpec) -> Result<Option<[f64; 6]>, RobotError> {
        let obs = self.robot.reset(scene)?;
        self.since = 0.0;
        self.last_error = None;
        Ok(Some(obs.proprio.joint_positions))
    }

    fn judge(&mut self) -> Option<&mut dyn SuccessJudge> {
        Some(self)
    }

    fn gripper_opening(&mut self) -> Option<f64> {
        Robot::observe(&mut self.robot)
            .ok()
            .map(|o| o.proprio.gripper)
    }

    fn demo_scene(&mut self) -> Option<&mut dyn DemoScene> {
        Some(&mut self.robot)
    }
}

/// The embedded scene and, after a reset, the start joints it waits for (frozen) before it
/// follows the arm again, so the arm's way back to the start does not disturb the new layout.
#[derive(Debug, Default)]
pub(crate) struct SceneSlot {
    pub(crate) scene: Option<Box<dyn EmulatedScene>>,
    waiting_for: Option<[f64; 6]>,
}

impl SceneSlot {
    fn scene(&mut self) -> Result<&mut Box<dyn EmulatedScene>, RobotError> {
        self.scene.as_mut().ok_or_else(|| {
            RobotError::NotReady("sadp-ursim has no scene embedded: no target points".into())
        })
    }
}

fn arrived(q: &[f64; 6], start: &[f64; 6]) -> bool {
    q.iter().zip(start).all(|(a, b)| (a - b).abs() <= ARRIVED)
}

pub(super) fn step(shared: &Shared, q: &[f64; 6], opening: f64, time: f64) {
    let mut slot = lock(&shared.scene);
    if slot.waiting_for.is_some_and(|s| arrived(q, &s)) {
        slot.waiting_for = None;
    }
    if slot.waiting_for.is_some() {
        return;
    }
    if let Some(s) = slot.scene.as_mut() {
        // Step on the cycles that cross a scene period boundary.
        let k = (time / super::state::CYCLE).round() as u64;
        let every = (SCENE_PERIOD / super::state::CYCLE).round() as u64;
        if k.is_multiple_of(every.max(1)) {
            s.step(q, opening, SCENE_PERIOD);
        }
    }
}

/// Resets the embedded scene; it stays frozen until the arm reaches the start joints (if the
/// scene names them).
pub(super) fn reset(shared: &Shared, scene: SceneSpec) -> Result<Option<[f64; 6]>, RobotError> {
    let q = lock(&shared.ctl).q;
    let mut slot = lock(&shared.scene);
    let start = slot.scene()?.reset(scene)?;
    slot.waiting_for = start.filter(|s| !arrived(&q, s));
    Ok(start)
}

pub(super) fn points(shared: &Shared, objects: &[String]) -> Result<Vec<[f32; 3]>, RobotError> {
    lock(&shared.scene).scene()?.target_points(objects)
}

/// Runs `f` on the embedded scene's privileged view (`error` when it has none).
pub(super) fn with_demo<T>(
    shared: &Shared,
    f: impl FnOnce(&mut dyn DemoScene) -> T,
) -> Result<T, RobotError> {
    let mut slot = lock(&shared.scene);
    let scene = slot.scene()?;
    match scene.demo_scene() {
        Some(d) => Ok(f(d)),
        None => Err(RobotError::NotReady(
            "the embedded scene offers no privileged geometry".into(),
        )),
    }
}

pub(super) fn task_success(shared: &Shared) -> Result<Option<bool>, RobotError> {
    match lock(&shared.scene).scene()?.judge() {
        Some(judge) => judge.task_success(),
        None => Ok(None),
    }
}

/// Target points (and resets, and the task judge) served by an emulator's embedded scene, in
/// the same process.
#[derive(Debug, Clone)]
pub struct UrSimPoints {
    shared: Arc<Shared>,
}

impl UrSimPoints {
    pub(super) fn new(shared: Arc<Shared>) -> Self {
        Self { shared }
    }
}

impl TargetPointSource for UrSimPoints {
    fn target_points(&mut self, objects: &[String]) -> Result<Vec<[f32; 3]>, RobotError> {
        points(&self.shared, objects)
    }

    /// The embedded simulator's surface samples of the objects.
    fn points_source(&self) -> &str {
        "truth"
    }

    fn reset_scene(&mut self, scene: SceneSpec) -> Result<Option<[f64; 6]>, RobotError> {
        reset(&self.shared, scene)
    }

    fn judge(&mut self) -> Option<&mut dyn SuccessJudge> {
        Some(self)
    }
}

impl SuccessJudge for UrSimPoints {
    fn task_success(&mut self) -> Result<Option<bool>, RobotError> {
        task_success(&self.shared)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use sadp_core::{Observation, Pose, Proprio};
    use sadp_robot::{ApplyReport, RobotStatus, SceneSpec};

    /// A test double that records the last action and reports one point at its TCP.
    #[derive(Debug, Default)]
    struct Recorder {
        last: Option<Action>,
        objects: Vec<String>,
        applies: usize,
    }

    impl Robot for Recorder {
        fn kind(&self) -> &str {
            "recorder"
        }
        fn reset(&mut self, _: SceneSpec) -> Result<Observation, RobotError> {
            Robot::observe(self)
        }
        fn set_target_objects(&mut self, names: &[String]) -> Result<(), RobotError> {
            self.objects = names.to_vec();
            Ok(())
        }
        fn observe(&mut self) -> Result<Observation, RobotError> {
            let tcp = self.last.map_or(Pose::IDENTITY, |a| a.tcp);
            let p = tcp.position.map(|v| v as f32);
            Ok(Observation {
                t: 0.0,
                proprio: Proprio {
                    joint_positions: [0.0; 6],
                    joint_velocities: [0.0; 6],
                    tcp,
                    gripper: 1.0,
                },
                target_points: self.objects.iter().map(|_| p).collect(),
                rgb: None,
                depth: None,
            })
        }
        fn apply(&mut self, action: &Action) -> Result<ApplyReport, RobotError> {
            self.last = Some(*action);
            self.applies += 1;
            Ok(ApplyReport::default())
        }
        fn stop(&mut self) -> Result<(), RobotError> {
            Ok(())
        }
        fn status(&self) -> RobotStatus {
            RobotStatus::Ready
        }
    }

    impl SuccessJudge for Recorder {
        fn task_success(&mut self) -> Result<Option<bool>, RobotError> {
            Ok(None)
        }
    }

    impl DemoScene for Recorder {
        fn observe(&mut self) -> Result<Observation, String> {
            Robot::observe(self).map_err(|e| e.to_string())
        }
        fn apply(&mut self, action: &Action) -> Result<(), String> {
            Robot::apply(self, action)
                .map(|_| ())
                .map_err(|e| e.to_string())
        }
        fn object_aabb(&self, _: &str) -> Option<([f64; 3], [f64; 3])> {
            None
        }
        fn drop_point(&self, _: &str) -> Option<[f64; 3]> {
            None
        }
        fn drawer_opening(&self) -> Option<f64> {
            None
        }
        fn primitive_complete(&self, _: &sadp_core::Subgoal) -> bool {
            false
        }
    }

    #[test]
    fn robot_scene_follows_the_arm_at_its_period_and_serves_its_points() {
        let kin = Ur5eKinematics::new();
        let mut scene = RobotScene::new(Recorder::default(), kin, 0.1);
        let q = sadp_robot::kinematics::HOME_Q;
        for _ in 0..25 {
            scene.step(&q, 0.0, 0.01);
        }
        assert_eq!(scene.inner().applies, 2);
        let sent = scene.inner().last.unwrap();
        assert_eq!(sent.gripper, 0.0);
        let fk = kin.forward(&q).translation;
        assert!((0..3).all(|i| (sent.tcp.position[i] - fk[i]).abs() < 1e-12));
        let pts = scene.target_points(&["cube".to_owned()]).unwrap();
        assert_eq!(pts, vec![fk.map(|v| v as f32)]);
        assert!(scene.last_error().is_none());
    }
}
