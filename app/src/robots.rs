//! The robot backends `--robot` names, and the one factory that opens them: every robot a command
//! drives (the workstation, `calibrate`, `eval`, `generate`) comes from [`connect`] or
//! [`limited`], behind the one safety wrapper ([`sadp_robot::Limited`]: workspace box and step
//! limit, each clamp reported). `scripts/check_architecture.py` keeps backends from being opened
//! anywhere else.

use anyhow::Context;

use sadp_core::{Action as RobotAction, Observation};
use sadp_perception::PerceptionHandle;
use sadp_robot::{ApplyReport, Limited, Limits, Robot, RobotError, RobotStatus, SceneSpec};

use crate::wiring::sim::SimPoints;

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

/// The simulator with its default configuration (`--robot sim`), unwrapped and on its
/// ground-truth points: only this factory (which gives it its `SADP_SIM_POINTS`) and tests call
/// it.
pub(crate) fn sim() -> sadp_sim::SimRobot {
    sadp_sim::SimRobot::new(sadp_sim::SimConfig::default())
}

/// The safety limits every robot of `kind` is wrapped in: the simulator's and the kinematic
/// stand-in's table workspace ([`Limits::default`]); the UR5e's come from its driver's
/// configuration ([`crate::wiring::ur5e::limits`]) when it connects.
pub(crate) fn default_limits() -> Limits {
    Limits::default()
}

/// `robot` behind the one safety wrapper (workspace box, step limit; every clamp reported in
/// the step's `ApplyReport::clamped`). Every robot a command drives goes through here.
pub(crate) fn limited<R: Robot>(robot: R, limits: Limits) -> Limited<R> {
    Limited::new(robot, limits)
}

/// The simulator as `SADP_SIM_POINTS` (read through `var`) configures it, with its camera
/// pipeline's handle when a camera gives its target points ([`crate::wiring::sim`]).
fn configured_sim(
    var: impl Fn(&str) -> Option<String>,
) -> anyhow::Result<(sadp_sim::SimRobot, Option<PerceptionHandle>)> {
    let points = SimPoints::from_vars(var)?;
    Ok(crate::wiring::sim::with_points(sim(), points)?)
}

/// The simulator behind its limits, as `SADP_SIM_POINTS` configures it (for `generate`, which
/// needs its privileged scene too).
pub(crate) fn limited_sim() -> anyhow::Result<Limited<sadp_sim::SimRobot>> {
    let (robot, _) = configured_sim(|k| std::env::var(k).ok())?;
    Ok(limited(robot, default_limits()))
}

/// An opened backend: the robot, and the perception pipeline its target points come from when a
/// camera gives them (the TUI lists clusters, takes picks and logs the operator view through it).
pub(crate) struct Backend {
    pub(crate) robot: Box<dyn Robot>,
    pub(crate) perception: Option<PerceptionHandle>,
}

/// Opens the robot backend `kind`, behind its safety limits ([`limited`]).
pub(crate) fn connect(kind: RobotKind) -> anyhow::Result<Backend> {
    connect_with(kind, |k| std::env::var(k).ok())
}

/// [`connect`] with the environment read through `var` (the UR5e's `SADP_UR_*`; tests pass
/// their own).
pub(crate) fn connect_with(
    kind: RobotKind,
    var: impl Fn(&str) -> Option<String> + Copy,
) -> anyhow::Result<Backend> {
    let plain = |robot: Box<dyn Robot>| Backend {
        robot: Box::new(limited(robot, default_limits())),
        perception: None,
    };
    Ok(match kind {
        // SADP_SIM_POINTS: the scene's samples or its camera through perception.
        RobotKind::Sim => {
            let (robot, perception) = configured_sim(var)?;
            Backend {
                robot: Box::new(limited(robot, default_limits())),
                perception,
            }
        }
        RobotKind::Kinematic => {
            SimPoints::refuse_for(kind.name(), var)?;
            plain(Box::new(crate::kinematic_robot::KinematicRobot::new()))
        }
        // SADP_UR_HOST, SADP_UR_PORT_BASE, SADP_UR_POINTS, SADP_UR_LATE_MS (see
        // docs/OPERATOR.md); a real arm or `sadp-ursim`.
        RobotKind::Ur5e => {
            SimPoints::refuse_for(kind.name(), var)?;
            let (robot, perception) = crate::wiring::ur5e::connect_with(var).context("UR5e")?;
            let limits = crate::wiring::ur5e::limits(robot.config());
            Backend {
                robot: Box::new(limited(robot, limits)),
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
            let unavailable = Unavailable {
                kind: kind.name().to_owned(),
                why: why.clone(),
            };
            let robot = Box::new(limited(unavailable, default_limits()));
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

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]
    use super::*;
    use sadp_core::{Pose, TaskId};

    const SCENE: SceneSpec = SceneSpec {
        task: TaskId::PutRubbishInBin,
        seed: 3,
    };

    fn dist(a: &[f64; 3], b: &[f64; 3]) -> f64 {
        (0..3).map(|i| (a[i] - b[i]).powi(2)).sum::<f64>().sqrt()
    }

    /// Commands a TCP 0.3 m below the workspace's floor from where the arm is: the factory's
    /// robot must clamp it into the box and to one step, say so, and move no farther.
    fn below_the_floor_is_clamped(robot: &mut dyn Robot, limits: Limits) {
        let before = robot.observe().expect("observe").proprio.tcp;
        let mut target = before.position;
        target[2] = limits.min[2] - 0.3;
        let action = RobotAction::new(Pose::new(target, before.orientation).unwrap(), 1.0).unwrap();
        let report = robot
            .apply(&action)
            .expect("a clamped step is not an error");
        let notes = report.clamped.join("; ");
        assert!(notes.contains("clamped to workspace"), "{notes}");
        assert!(notes.contains("limited to"), "{notes}");
        let after = robot.observe().expect("observe").proprio.tcp.position;
        let moved = dist(&before.position, &after);
        assert!(
            moved <= limits.max_step() + 2e-3,
            "{} moved {moved:.4} m in one step (limit {:.4} m)",
            robot.kind(),
            limits.max_step()
        );
        assert!(
            after[2] >= limits.min[2] - 2e-3,
            "below the floor: {after:?}"
        );
    }

    #[test]
    fn the_simulator_and_the_stand_in_come_limited() {
        for kind in [RobotKind::Sim, RobotKind::Kinematic] {
            let mut robot = connect_with(kind, |_| None).unwrap().robot;
            robot.reset(SCENE).unwrap();
            below_the_floor_is_clamped(robot.as_mut(), default_limits());
        }
    }

    /// The UR5e through the same factory as `--robot ur5e`, against sadp-ursim on loopback,
    /// limited by the driver's own workspace and step (one definition).
    #[test]
    fn the_ur5e_comes_limited_by_its_drivers_workspace() {
        let mut emu = None;
        for k in 0..200u16 {
            let base = 42_000 + (std::process::id() as u16 % 500) * 10 + k * 10;
            let cfg = sadp_ursim::UrSimConfig {
                port_base: Some(base),
                powered: true,
                ..sadp_ursim::UrSimConfig::default()
            };
            if let Ok(e) = sadp_ursim::UrSim::start(cfg) {
                emu = Some((e, base));
                break;
            }
        }
        let (_emu, base) = emu.expect("an emulator on a free port base");
        let vars = move |k: &str| match k {
            "SADP_UR_HOST" => Some("127.0.0.1".to_owned()),
            "SADP_UR_PORT_BASE" => Some(base.to_string()),
            "SADP_UR_LATE_MS" => Some("1000".to_owned()),
            _ => None,
        };
        let mut robot = connect_with(RobotKind::Ur5e, vars).unwrap().robot;
        let (cfg, _, _) = crate::wiring::ur5e::from_vars(vars).unwrap();
        let limits = crate::wiring::ur5e::limits(&cfg);
        assert!((limits.max_step() - cfg.max_step).abs() < 1e-12);
        assert_eq!(
            (limits.min, limits.max),
            (cfg.workspace.min, cfg.workspace.max)
        );
        below_the_floor_is_clamped(robot.as_mut(), limits);
    }

    #[test]
    fn a_bad_ur5e_variable_is_refused_naming_it() {
        let vars = |k: &str| (k == "SADP_UR_PORT_BASE").then(|| "not-a-port".to_owned());
        let err = connect_with(RobotKind::Ur5e, vars)
            .err()
            .expect("a bad port base");
        assert!(format!("{err:#}").contains("SADP_UR_PORT_BASE"), "{err:#}");
    }
}
