//! Why a robot, camera or target-point call failed.

/// Why a robot call failed. Messages name the value or connection at fault.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RobotError {
    #[error("invalid action: {0}")]
    InvalidAction(String),
    #[error("target unreachable: {0}")]
    Unreachable(String),
    #[error("robot not ready: {0}")]
    NotReady(String),
    #[error("connection to {endpoint} lost: {reason}")]
    Connection { endpoint: String, reason: String },
    #[error("robot fault: {0}")]
    Fault(String),
    /// A stop is in force (the operator's e-stop or a signal): nothing moves until the operator
    /// recovers ([`Robot::recover`]).
    #[error("robot stopped: {0}")]
    Stopped(String),
    #[error("unknown target object {0:?} in this scene")]
    UnknownObject(String),
    /// Perception cannot give current target points (no camera, stale or dropped frame, wrong
    /// calibration, target lost): the rollout pauses with this message.
    #[error("perception: {0}")]
    Perception(String),
    #[error("{0}")]
    Other(String),
}
