//! Where the target points of an observation come from, and who can judge a task's success.

use crate::{RobotError, SceneSpec};

/// Whether the whole task has succeeded, as something that sees the world judges it: the
/// simulator's predicate, or the emulator's embedded simulator over its control channel. The one
/// judge of generation, eval and the emulator.
pub trait SuccessJudge: Send {
    /// `Ok(Some(success))` now; `Ok(None)` where this judge cannot tell.
    fn task_success(&mut self) -> Result<Option<bool>, RobotError>;
}

/// Where the target points of an observation come from (a camera through perception, or the
/// simulator world embedded for `sadp-ursim` rollouts). Points are in the controller's base frame
/// (the frame of `actual_TCP_pose`), metres.
pub trait TargetPointSource: Send {
    /// Points of the named objects in the robot base frame (metres), observed now.
    fn target_points(&mut self, objects: &[String]) -> Result<Vec<[f32; 3]>, RobotError>;

    /// Called by [`crate::Robot::reset`]: a source that owns its world (the emulator's embedded
    /// simulator) re-arranges it for `scene` and returns the joints the arm must start from. A
    /// camera has nothing to re-arrange: `Ok(None)` (the default), and the arm goes to its
    /// configured home joints.
    fn reset_scene(&mut self, _scene: SceneSpec) -> Result<Option<[f64; 6]>, RobotError> {
        Ok(None)
    }

    /// The source's success judge, when it has one (the emulator's simulator has; a camera has
    /// not: `None`, the default).
    fn judge(&mut self) -> Option<&mut dyn SuccessJudge> {
        None
    }
}
