//! Why perception failed: one line naming the file, device, value or age at fault.

use sadp_robot::RobotError;

/// A perception failure. Converts into [`RobotError::Perception`], which pauses a rollout with
/// the message instead of feeding the policy old or wrong points.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PerceptionError {
    /// No camera could be opened (unplugged, driver missing).
    #[error("{0}")]
    NoCamera(String),
    /// The newest frame is older than the allowed age, or none arrived.
    #[error("stale camera frame: {0}")]
    Stale(String),
    /// A file could not be read or written.
    #[error("{path}: {reason}")]
    File { path: String, reason: String },
    /// A file was read but its content is wrong.
    #[error("{path}: {reason}")]
    Format { path: String, reason: String },
    /// The calibration belongs to another camera.
    #[error(
        "calibration {path} is for camera serial {file_serial}, but the attached camera is {camera_serial}: recalibrate or pick that camera's file"
    )]
    SerialMismatch {
        path: String,
        file_serial: String,
        camera_serial: String,
    },
    /// The recorded sequence has no more frames.
    #[error("recorded sequence {0} ended")]
    SequenceEnded(String),
    /// No target can be selected or tracked (no clusters, nothing picked, target lost).
    #[error("target selection: {0}")]
    Selection(String),
    /// The camera sidecar process failed.
    #[error("camera sidecar: {0}")]
    Sidecar(String),
}

impl From<PerceptionError> for RobotError {
    fn from(e: PerceptionError) -> Self {
        RobotError::Perception(e.to_string())
    }
}
