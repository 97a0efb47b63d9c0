//! The world the emulated arm acts in. With a scene embedded (e.g. the simulator's, through an
//! adapter), `sadp-ursim` is a UR5e stand-in for a whole SADP rollout: the scene follows the
//! arm's joints and gripper, and observations take their target points from it through the
//! same [`TargetPointSource`] interface a RealSense adapter implements.

use std::sync::Arc;

use sadp_core::Action;

use crate::kinematics::Ur5eKinematics;
use crate::ur5e::TargetPointSource;
use crate::{Robot, RobotError};

use super::{Shared, lock};

/// Scene steps happen every this many seconds of emulated time.
const SCENE_PERIOD: f64 = 0.01;

/// A world driven by the emulated arm.
pub trait EmulatedScene: Send + std::fmt::Debug {
    /// Advances the world by `dt` with the arm at joints `q` and the gripper at `gripper_opening`
    /// (0 closed … 1 open).
    fn step(&mut self, q: &[f64; 6], gripper_opening: f64, dt: f64);
    /// Points of the named objects in the robot base frame (metres), as a camera sees them now.
    fn target_points(&mut self, objects: &[String]) -> Result<Vec<[f32; 3]>, RobotError>;
}

/// Any [`Robot`] (the simulator's `SimRobot`) as the emulator's world: every `period` of emulated
/// time its arm is sent to the emulated arm's TCP pose (so its objects react to the emulated
/// arm), and its observations give the target points.
#[derive(Debug)]
pub struct RobotScene<R> {
    robot: R,
    kin: Ur5eKinematics,
    period: f64,
    since: f64,
    last_error: Option<String>,
}

impl<R: Robot + std::fmt::Debug> RobotScene<R> {
    /// Wraps `robot`; `kin` must be the emulator's kinematics (same TCP offset as the robot's).
    pub fn new(robot: R, kin: Ur5eKinematics, period: f64) -> Self {
        Self {
            robot,
            kin,
            period: period.max(super::state::CYCLE),
            since: 0.0,
            last_error: None,
        }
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

impl<R: Robot + std::fmt::Debug> EmulatedScene for RobotScene<R> {
    fn step(&mut self, q: &[f64; 6], gripper_opening: f64, dt: f64) {
        self.since += dt;
        if self.since + 1e-9 < self.period {
            return;
        }
        self.since = 0.0;
        let tcp = self.kin.forward(q).to_pose();
        let result = Action::new(tcp, gripper_opening.clamp(0.0, 1.0))
            .map_err(|e| RobotError::InvalidAction(e.to_string()))
            .and_then(|a| self.robot.apply(&a));
        self.last_error = result.err().map(|e| e.to_string());
    }

    fn target_points(&mut self, objects: &[String]) -> Result<Vec<[f32; 3]>, RobotError> {
        self.robot.set_target_objects(objects)?;
        Ok(self.robot.observe()?.target_points)
    }
}

pub(super) fn step(shared: &Shared, q: &[f64; 6], opening: f64, time: f64) {
    let mut scene = lock(&shared.scene);
    if let Some(s) = scene.as_mut() {
        // Step on the cycles that cross a scene period boundary.
        let k = (time / super::state::CYCLE).round() as u64;
        let every = (SCENE_PERIOD / super::state::CYCLE).round() as u64;
        if k.is_multiple_of(every.max(1)) {
            s.step(q, opening, SCENE_PERIOD);
        }
    }
}

/// The control channel's answer to `points a,b`: `points x,y,z x,y,z …` or `error <why>`.
pub(super) fn points_reply(shared: &Shared, names: &str) -> String {
    let objects: Vec<String> = names
        .split(',')
        .map(str::trim)
        .filter(|n| !n.is_empty())
        .map(str::to_owned)
        .collect();
    match scene_points(shared, &objects) {
        Ok(pts) => {
            let mut out = String::from("points");
            for p in pts {
                out.push_str(&format!(" {},{},{}", p[0], p[1], p[2]));
            }
            out
        }
        Err(e) => format!("error {e}"),
    }
}

/// Parses a `points …` reply; `error …` becomes the error it names.
pub fn parse_points_reply(line: &str) -> Result<Vec<[f32; 3]>, RobotError> {
    let line = line.trim();
    if let Some(why) = line.strip_prefix("error ") {
        return Err(RobotError::NotReady(format!("sadp-ursim scene: {why}")));
    }
    let Some(rest) = line.strip_prefix("points") else {
        return Err(RobotError::Other(format!(
            "unexpected points reply {line:?}"
        )));
    };
    rest.split_whitespace()
        .map(|t| {
            let v: Vec<f32> = t.split(',').filter_map(|x| x.parse().ok()).collect();
            match v[..] {
                [x, y, z] if v.iter().all(|c| c.is_finite()) => Ok([x, y, z]),
                _ => Err(RobotError::Other(format!(
                    "bad point {t:?} in points reply"
                ))),
            }
        })
        .collect()
}

/// Target points served by an emulator's embedded scene.
#[derive(Debug, Clone)]
pub struct UrSimPoints {
    shared: Arc<Shared>,
}

impl UrSimPoints {
    pub(super) fn new(shared: Arc<Shared>) -> Self {
        Self { shared }
    }
}

fn scene_points(shared: &Shared, objects: &[String]) -> Result<Vec<[f32; 3]>, RobotError> {
    match lock(&shared.scene).as_mut() {
        Some(s) => s.target_points(objects),
        None => Err(RobotError::NotReady(
            "sadp-ursim has no scene embedded: no target points".into(),
        )),
    }
}

impl TargetPointSource for UrSimPoints {
    fn target_points(&mut self, objects: &[String]) -> Result<Vec<[f32; 3]>, RobotError> {
        scene_points(&self.shared, objects)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{ApplyReport, RobotStatus, SceneSpec};
    use sadp_core::{Observation, Pose, Proprio};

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
            self.observe()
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

    #[test]
    fn robot_scene_follows_the_arm_at_its_period_and_serves_its_points() {
        let kin = Ur5eKinematics::new();
        let mut scene = RobotScene::new(Recorder::default(), kin, 0.1);
        let q = super::super::HOME_Q;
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
