//! Who can judge a task's success, its subgoals and the scene's gripper.

use sadp_core::Subgoal;

use crate::RobotError;

/// What sees the world and judges it: the simulator's predicates, or the emulator's embedded
/// simulator over its control channel. The one judge of generation, eval (its verdict, the
/// oracle's switch and the progress table) and the emulator, reached through
/// [`crate::Robot::success_judge`].
pub trait SuccessJudge: Send {
    /// `Ok(Some(success))` now; `Ok(None)` where this judge cannot tell.
    fn task_success(&mut self) -> Result<Option<bool>, RobotError>;
    /// Whether `subgoal`'s completion predicate holds now; `Ok(None)` (the default) where this
    /// judge cannot tell.
    fn subgoal_complete(&mut self, subgoal: &Subgoal) -> Result<Option<bool>, RobotError> {
        let _ = subgoal;
        Ok(None)
    }
    /// The scene's fingers' opening now (0 closed … 1 open), for the oracle's rest rule;
    /// `Ok(None)` (the default) where this judge cannot tell.
    fn gripper_opening(&mut self) -> Result<Option<f64>, RobotError> {
        Ok(None)
    }
}
