//! Episode files (DESIGN.md §4.3, docs/FORMATS.md): an MCAP file per rollout or demonstration,
//! protobuf messages with embedded FileDescriptorSets, chunked with zstd, with summary and
//! message indexes, readable up to the last complete chunk when the recorder was killed.

mod codec;
mod error;
mod reader;
mod scan;
mod schemas;
mod writer;

use sadp_core::{Frame, Pose, RgbImage};

pub use error::EpisodeError;
pub use reader::{ChannelInfo, EpisodeContents, EpisodeReader, RecoveryReport};
pub use writer::{EpisodeWriter, FinishedEpisode, WriterOptions};

/// Topic of `sadp.Frame` (one per step).
pub const TOPIC_FRAME: &str = "/sadp/frame";
/// Topic of the raw target points, `foxglove.PointCloud` in the world frame (one per step).
pub const TOPIC_TARGET_POINTS: &str = "/sadp/target_points";
/// Topic of the TCP pose, `foxglove.PoseInFrame` (one per step).
pub const TOPIC_TCP: &str = "/sadp/tcp";
/// Topic of the camera image, `foxglove.RawImage` `rgb8` (optional, one per step that has one).
pub const TOPIC_RGB: &str = "/sadp/camera/rgb";
/// Topic of events, `foxglove.Log` (subgoal switches, overrides, e-stop, errors).
pub const TOPIC_EVENTS: &str = "/sadp/events";
/// Name of the MCAP metadata record that carries [`sadp_core::EpisodeMeta`].
pub const METADATA_NAME: &str = "sadp.episode";
/// Frame id of points and poses (the robot base / world frame).
pub const WORLD_FRAME_ID: &str = "world";
/// Frame id of camera images.
pub const CAMERA_FRAME_ID: &str = "camera";

/// Everything recorded for one control step.
#[derive(Debug, Clone, PartialEq)]
pub struct StepRecord {
    /// The `sadp.Frame` (step, t, proprio, action, active subgoal, p_t, source).
    pub frame: Frame,
    /// Raw target-object points, world frame, metres, before sampling.
    pub target_points: Vec<[f32; 3]>,
    /// TCP pose in the world frame.
    pub tcp: Pose,
    /// Optional camera image.
    pub rgb: Option<RgbImage>,
}

/// Severity of an event (the levels of `foxglove.Log`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum EventLevel {
    Debug,
    Info,
    Warning,
    Error,
    Fatal,
}

/// One event of the episode (`/sadp/events`).
#[derive(Debug, Clone, PartialEq)]
pub struct EventRecord {
    /// Time in seconds (the same clock as [`Frame::t`], nanosecond resolution).
    pub t: f64,
    pub level: EventLevel,
    pub text: String,
}
