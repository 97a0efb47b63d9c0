//! The robot backends `--robot` names, and the one factory that opens them (the workstation,
//! `calibrate` and `eval` all go through [`connect`]).

use anyhow::Context;

use sadp_core::{Action as RobotAction, Observation};
use sadp_perception::PerceptionHandle;
use sadp_robot::{ApplyReport, Robot, RobotError, RobotStatus, SceneSpec};

/// A robot backend (`--robot`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub(crate) enum RobotKind {
    /// The in-process simulator.
    Sim,
    /// A UR5e over RTDE (SADP_UR_HOST, SADP_UR_PORT_BASE, SADP_UR_POINTS); `sadp-ursim` on
    /// loopback.
    Ur5e,
    /// No physics: the TCP follows each reachable target (for scripts and tests).
    Kinematic,
}

impl RobotKind {
    /// The `--robot` value.
    pub(crate) fn name(self) -> &'static str {
        match self {
            Self::Sim => "sim",
            Self::Ur5e => "ur5e",
            Self::Kinematic => "kinematic",
        }
    }
}

/// The simulator with its default configuration (`--robot sim`).
pub(crate) fn sim() -> sadp_sim::SimRobot {
    sadp_sim::SimRobot::new(sadp_sim::SimConfig::default())
}

/// An opened backend: the robot, and the perception pipeline its target points come from when a
/// camera gives them (the TUI lists clusters, takes picks and logs the operator view through it).
pub(crate) struct Backend {
    pub(crate) robot: Box<dyn Robot>,
    pub(crate) perception: Option<PerceptionHandle>,
}

/// Opens the robot backend `kind`.
pub(crate) fn connect(kind: RobotKind) -> anyhow::Result<Backend> {
    let plain = |robot: Box<dyn Robot>| Backend {
        robot,
        perception: None,
    };
    Ok(match kind {
        RobotKind::Sim => plain(Box::new(sim())),
        RobotKind::Kinematic => plain(Box::new(crate::kinematic_robot::KinematicRobot::new())),
        // SADP_UR_HOST, SADP_UR_PORT_BASE, SADP_UR_POINTS, SADP_UR_LATE_MS (see
        // docs/OPERATOR.md); a real arm or `sadp-ursim`.
        RobotKind::Ur5e => {
            let (robot, perception) = crate::wiring::ur5e::connect_from_env().context("UR5e")?;
            Backend {
                robot: Box::new(robot),
                perception,
            }
        }
    })
}

/// The backend for `kind`, or a stand-in robot that refuses every command with the reason the
/// backend could not be opened (the app keeps running and shows it).
pub(crate) fn open(kind: RobotKind) -> (Backend, Option<String>) {
    match connect(kind) {
        Ok(b) => (b, None),
        Err(e) => {
            let why = format!("{e:#}");
            let robot = Box::new(Unavailable {
                kind: kind.name().to_owned(),
                why: why.clone(),
            });
            (
                Backend {
                    robot,
                    perception: None,
                },
                Some(why),
            )
        }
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
    /// Not this robot's problem to report: its own error says why nothing runs.
    fn gripper_feedback(&self) -> sadp_robot::GripperFeedback {
        sadp_robot::GripperFeedback::Position
    }
}
