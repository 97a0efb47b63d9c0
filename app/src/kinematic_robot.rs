//! `--robot kinematic`: a stand-in robot with **no physics** — the TCP goes exactly to each
//! commanded pose the UR5e can reach (UR5e inverse kinematics from `sadp-robot`), the gripper
//! follows its command, and each target object is a fixed cloud of points placed from the seed.
//! It never judges success and never moves objects. It exists so scripts, demos and end-to-end
//! tests run the whole workstation (record, label, review, queue) without the simulator; the
//! status line and the episode's robot kind (`kinematic`) say so.

use std::f64::consts::FRAC_PI_2;

use sadp_core::{Action as RobotAction, Observation};
use sadp_robot::kinematics::{Transform, Ur5eKinematics};
use sadp_robot::{
    ApplyReport, CONTROL_PERIOD as DT, ProprioBuilder, Robot, RobotError, RobotStatus, SceneSpec,
};

const HOME: [f64; 6] = [0.0, -FRAC_PI_2, FRAC_PI_2, -FRAC_PI_2, -FRAC_PI_2, 0.0];

/// The kinematic stand-in (see the module docs).
pub(crate) struct KinematicRobot {
    kin: Ur5eKinematics,
    q: [f64; 6],
    proprio: ProprioBuilder,
    gripper: f64,
    targets: Vec<String>,
    points: Vec<[f32; 3]>,
    seed: u64,
    stopped: Option<String>,
    steps: u64,
}

impl KinematicRobot {
    pub(crate) fn new() -> Self {
        Self {
            kin: Ur5eKinematics::new(),
            q: HOME,
            proprio: ProprioBuilder::new(),
            gripper: 1.0,
            targets: Vec::new(),
            points: Vec::new(),
            seed: 0,
            stopped: None,
            steps: 0,
        }
    }

    fn place_objects(&mut self) {
        self.points.clear();
        let mut state = self
            .seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        let mut jitter = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((state >> 33) as f64 / (1u64 << 31) as f64 - 0.5) * 0.04
        };
        for i in 0..self.targets.len() {
            let c = [
                0.35 + 0.12 * i as f64 + jitter(),
                -0.15 + 0.3 * (i % 2) as f64 + jitter(),
                0.03,
            ];
            for dx in 0..5 {
                for dy in 0..5 {
                    for dz in 0..2 {
                        self.points.push([
                            (c[0] + (dx as f64 - 2.0) * 0.01) as f32,
                            (c[1] + (dy as f64 - 2.0) * 0.01) as f32,
                            (c[2] + dz as f64 * 0.02) as f32,
                        ]);
                    }
                }
            }
        }
    }
}

impl Robot for KinematicRobot {
    fn kind(&self) -> &str {
        "kinematic"
    }

    fn reset(&mut self, scene: SceneSpec) -> Result<Observation, RobotError> {
        self.q = HOME;
        self.proprio.rest();
        self.gripper = 1.0;
        self.seed = scene.seed;
        self.stopped = None;
        self.steps = 0;
        self.place_objects();
        self.observe()
    }

    fn set_target_objects(&mut self, names: &[String]) -> Result<(), RobotError> {
        self.targets = names.to_vec();
        self.place_objects();
        Ok(())
    }

    fn observe(&mut self) -> Result<Observation, RobotError> {
        let tcp = self.kin.forward(&self.q).to_pose();
        Ok(Observation {
            t: self.steps as f64 * DT,
            proprio: self.proprio.build(self.q, tcp, self.gripper),
            target_points: self.points.clone(),
            rgb: None,
            depth: None,
        })
    }

    fn apply(&mut self, action: &RobotAction) -> Result<ApplyReport, RobotError> {
        if let Some(reason) = &self.stopped {
            return Err(RobotError::NotReady(format!(
                "stopped ({reason}); reset first"
            )));
        }
        self.steps += 1;
        let mut report = ApplyReport::default();
        let target = Transform::from_pose(&action.tcp);
        self.proprio.begin_step(self.q);
        match self.kin.inverse_nearest(&target, &self.q) {
            Ok(q) => self.q = q,
            Err(e) => {
                report
                    .clamped
                    .push(format!("target {:?} not reached: {e}", action.tcp.position));
            }
        }
        self.gripper = action.gripper.clamp(0.0, 1.0);
        Ok(report)
    }

    fn stop(&mut self) -> Result<(), RobotError> {
        self.proprio.rest();
        self.stopped = Some("e-stop".into());
        Ok(())
    }

    /// An ideal gripper with nothing to grasp: its position sensor would read the command.
    fn gripper_feedback(&self) -> sadp_robot::GripperFeedback {
        sadp_robot::GripperFeedback::Position
    }

    fn status(&self) -> RobotStatus {
        match &self.stopped {
            Some(reason) => RobotStatus::Stopped {
                reason: reason.clone(),
            },
            None => RobotStatus::Ready,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use sadp_core::{Pose, TaskId};

    #[test]
    fn follows_reachable_targets_and_reports_the_rest() {
        let mut r = KinematicRobot::new();
        r.set_target_objects(&["rubbish".into(), "bin".into()])
            .unwrap();
        let obs = r
            .reset(SceneSpec {
                task: TaskId::PutRubbishInBin,
                seed: 3,
            })
            .unwrap();
        obs.validate().unwrap();
        assert_eq!(obs.target_points.len(), 100);
        let mut p = obs.proprio.tcp;
        p.position[2] -= 0.05;
        let rep = r
            .apply(&RobotAction {
                tcp: p,
                gripper: 0.0,
            })
            .unwrap();
        assert!(rep.clamped.is_empty(), "{:?}", rep.clamped);
        let o = r.observe().unwrap();
        assert!((o.proprio.tcp.position[2] - p.position[2]).abs() < 1e-6);
        assert_eq!(o.proprio.gripper, 0.0);
        let far = Pose::new([5.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]).unwrap();
        let rep = r
            .apply(&RobotAction {
                tcp: far,
                gripper: 1.0,
            })
            .unwrap();
        assert_eq!(rep.clamped.len(), 1);
        r.stop().unwrap();
        assert!(
            r.apply(&RobotAction {
                tcp: p,
                gripper: 1.0
            })
            .is_err()
        );
    }
}
