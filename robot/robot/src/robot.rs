//! The one interface every robot backend implements (simulator, UR5e, test doubles) and that
//! safety limits wrap as decorators.

use std::sync::Arc;

use sadp_core::{Action, Observation, TaskId};

use crate::{RobotError, SceneView, SuccessJudge};

/// Which scene to reset to: a task family and the seed of its randomised initial placement.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SceneSpec {
    pub task: TaskId,
    pub seed: u64,
}

/// Where a robot stands, as shown to the operator.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum RobotStatus {
    /// Ready to take actions.
    Ready,
    /// Stopped by `stop()` or an e-stop; needs a reset or recovery before moving again.
    Stopped { reason: String },
    /// The controller reports a fault (protective stop, dropped connection, …).
    Fault { reason: String },
}

/// What happened when an action was applied: clamps are reported, never silent.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ApplyReport {
    /// Human-readable notes on every clamp or limit applied to the commanded action.
    pub clamped: Vec<String>,
}

/// Stops a robot from any thread, at once: it does not wait for the call the robot is in (a
/// moveJ, a servo step), so the operator's e-stop and a signal always win. Taken from the robot
/// before it moves to its worker ([`Robot::stop_handle`]).
pub trait StopHandle: Send + Sync {
    /// Stops all motion now and keeps the robot stopped until [`Robot::recover`]. `Err` when the
    /// controller did not confirm the stop (the operator must not be told it stopped).
    fn stop(&self) -> Result<(), RobotError>;
    /// Whether a stop is in force.
    fn is_stopped(&self) -> bool;
}

/// What the operator confirmed when asking for a recovery.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Recovery {
    /// Unlock a protective stop (the operator has inspected its cause). Without it a protective
    /// stop is reported and left locked.
    pub unlock_protective_stop: bool,
}

/// A robot arm with a parallel gripper, seen through observations and driven by absolute TCP-pose
/// actions (DESIGN.md §4.1).
pub trait Robot: Send {
    /// `sim`, `ur5e`, … (names the proprio layout in the policy bundle).
    fn kind(&self) -> &str;
    /// Resets to a scene. Real robots may ignore the seed; they return the first observation.
    fn reset(&mut self, scene: SceneSpec) -> Result<Observation, RobotError>;
    /// Names the objects whose points form `Observation::target_points` (the plan's objects).
    fn set_target_objects(&mut self, names: &[String]) -> Result<(), RobotError>;
    /// Observes the current state.
    fn observe(&mut self) -> Result<Observation, RobotError>;
    /// Moves towards the action's target pose and gripper command for one control step.
    fn apply(&mut self, action: &Action) -> Result<ApplyReport, RobotError>;
    /// Stops all motion now (e-stop from the operator's side).
    fn stop(&mut self) -> Result<(), RobotError>;
    /// Current status.
    fn status(&self) -> RobotStatus;
    /// What this backend's gripper opening reports (the observation contract,
    /// [`crate::ProprioBuilder`]): measured finger position, or only the last command (the
    /// default: a backend that says nothing is taken to have no sensor).
    fn gripper_feedback(&self) -> crate::GripperFeedback {
        crate::GripperFeedback::Command
    }
    /// A handle that stops this robot from another thread without waiting for its current call;
    /// `None` where every call is short (the simulator: `stop` between steps is enough).
    fn stop_handle(&self) -> Option<Arc<dyn StopHandle>> {
        None
    }
    /// Clears a stop or a fault as the operator asked, without moving the arm. Robots whose
    /// `reset` clears a stop accept it as is.
    fn recover(&mut self, recovery: Recovery) -> Result<(), RobotError> {
        let _ = recovery;
        Ok(())
    }
    /// The scene's objects and camera as this backend knows them now, for the operator's 3D
    /// view; `None` (the default) where it knows none (a real arm: perception sees for it).
    fn scene_view(&self) -> Option<SceneView> {
        None
    }
    /// The judge of the task's success that sees this robot's world (the simulator's predicate,
    /// `sadp-ursim --scene`'s over its control channel); `None` (the default) where none does.
    fn success_judge(&mut self) -> Option<&mut dyn SuccessJudge> {
        None
    }
    /// The scene's privileged geometry (object boxes, drop points, the drawer, subgoal
    /// predicates) for the scripted operator that finishes a task from where a policy left it;
    /// shared, so nothing can move the arm through it. `None` (the default): a real arm.
    fn privileged_scene(&self) -> Option<&dyn crate::DemoScene> {
        None
    }
    /// Where the observations' target points come from, as episodes record it
    /// (`points_source`, docs/FORMATS.md): `truth` (the scene's own surface samples: the
    /// simulator's, or `sadp-ursim`'s embedded scene), `camera` (a camera through the perception
    /// pipeline: a RealSense, a replay, the simulator's D435 model), `camera:ideal` (the
    /// simulator's camera without its depth model) or `none` (the default: no target points).
    fn points_source(&self) -> &str {
        "none"
    }
}

/// A boxed robot is a robot (so the one safety wrapper, [`crate::Limited`], wraps whatever
/// backend a factory opened).
impl<R: Robot + ?Sized> Robot for Box<R> {
    fn kind(&self) -> &str {
        (**self).kind()
    }
    fn reset(&mut self, scene: SceneSpec) -> Result<Observation, RobotError> {
        (**self).reset(scene)
    }
    fn set_target_objects(&mut self, names: &[String]) -> Result<(), RobotError> {
        (**self).set_target_objects(names)
    }
    fn observe(&mut self) -> Result<Observation, RobotError> {
        (**self).observe()
    }
    fn apply(&mut self, action: &Action) -> Result<ApplyReport, RobotError> {
        (**self).apply(action)
    }
    fn stop(&mut self) -> Result<(), RobotError> {
        (**self).stop()
    }
    fn status(&self) -> RobotStatus {
        (**self).status()
    }
    fn gripper_feedback(&self) -> crate::GripperFeedback {
        (**self).gripper_feedback()
    }
    fn stop_handle(&self) -> Option<Arc<dyn StopHandle>> {
        (**self).stop_handle()
    }
    fn recover(&mut self, recovery: Recovery) -> Result<(), RobotError> {
        (**self).recover(recovery)
    }
    fn scene_view(&self) -> Option<SceneView> {
        (**self).scene_view()
    }
    fn success_judge(&mut self) -> Option<&mut dyn SuccessJudge> {
        (**self).success_judge()
    }
    fn privileged_scene(&self) -> Option<&dyn crate::DemoScene> {
        (**self).privileged_scene()
    }
    fn points_source(&self) -> &str {
        (**self).points_source()
    }
}
