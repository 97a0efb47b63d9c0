//! Where the target points of an observation come from.

use crate::{RobotError, SceneSpec, SuccessJudge};

/// Where the target points of an observation come from (a camera through perception, or the
/// simulator world embedded for `sadp-ursim` rollouts). Points are in the controller's base frame
/// (the frame of `actual_TCP_pose`), metres.
pub trait TargetPointSource: Send {
    /// Points of the named objects in the robot base frame (metres), observed now.
    fn target_points(&mut self, objects: &[String]) -> Result<Vec<[f32; 3]>, RobotError>;

    /// What kind of points these are, as episodes record it ([`crate::Robot::points_source`]):
    /// `truth` for a scene's own samples, `camera` (or `camera:ideal`) through perception.
    fn points_source(&self) -> &str;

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
