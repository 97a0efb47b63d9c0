//! Opening the robot backend named by `--robot`.

use sadp_core::{Action as RobotAction, Observation};
use sadp_robot::{ApplyReport, Robot, RobotError, RobotStatus, SceneSpec};

/// The robot for `kind` (`sim`, `ur5e`), or a stand-in that refuses every command with the
/// reason the backend could not be opened (the app keeps running and shows it).
pub(crate) fn open(kind: &str) -> (Box<dyn Robot>, Option<String>) {
    let result: Result<Box<dyn Robot>, String> = match kind {
        "sim" => Ok(Box::new(sadp_sim::SimRobot::new(
            sadp_sim::SimConfig::default(),
        ))),
        "kinematic" => Ok(Box::new(crate::kinematic_robot::KinematicRobot::new())),
        // SADP_UR_HOST, SADP_UR_PORT_BASE, SADP_UR_POINTS (see docs/OPERATOR.md); a real arm
        // or `sadp-ursim`.
        "ur5e" => crate::wiring::ur5e::connect_from_env()
            .map(|r| Box::new(r) as Box<dyn Robot>)
            .map_err(|e| format!("UR5e: {e}")),
        other => Err(format!(
            "unknown robot {other:?} (expected sim, ur5e or kinematic)"
        )),
    };
    match result {
        Ok(r) => (r, None),
        Err(why) => (
            Box::new(Unavailable {
                kind: kind.to_owned(),
                why: why.clone(),
            }),
            Some(why),
        ),
    }
}

/// A robot that could not be opened: every call fails with the reason.
struct Unavailable {
    kind: String,
    why: String,
}

impl Unavailable {
    fn err(&self) -> RobotError {
        RobotError::NotReady(format!("robot {}: {}", self.kind, self.why))
    }
}

impl Robot for Unavailable {
    fn kind(&self) -> &str {
        &self.kind
    }
    fn reset(&mut self, _scene: SceneSpec) -> Result<Observation, RobotError> {
        Err(self.err())
    }
    fn set_target_objects(&mut self, _names: &[String]) -> Result<(), RobotError> {
        Err(self.err())
    }
    fn observe(&mut self) -> Result<Observation, RobotError> {
        Err(self.err())
    }
    fn apply(&mut self, _action: &RobotAction) -> Result<ApplyReport, RobotError> {
        Err(self.err())
    }
    fn stop(&mut self) -> Result<(), RobotError> {
        Ok(())
    }
    fn status(&self) -> RobotStatus {
        RobotStatus::Fault {
            reason: self.why.clone(),
        }
    }
}
