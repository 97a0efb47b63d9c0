//! Who can judge a task's success.

use crate::RobotError;

/// Whether the whole task has succeeded, as something that sees the world judges it: the
/// simulator's predicate, or the emulator's embedded simulator over its control channel. The one
/// judge of generation, eval and the emulator.
pub trait SuccessJudge: Send {
    /// `Ok(Some(success))` now; `Ok(None)` where this judge cannot tell.
    fn task_success(&mut self) -> Result<Option<bool>, RobotError>;
}
