//! `sadp-core`: the domain types every part of the SADP workstation shares.
//!
//! Nothing here performs I/O except [`durable`] (the one atomic file replacement every crate
//! uses). Types enforce their invariants at construction, and every error
//! names the field and value at fault (see [`CoreError`]).

mod action;
mod clock;
pub mod durable;
mod episode;
mod error;
mod frame;
mod geometry;
mod labels;
mod observation;
mod plan;
pub mod rotation;
mod sampling;
mod task;
mod text;

pub use action::{ACTION_DIM, Action};
pub use clock::{Clock, SteppedClock, SystemClock};
pub use episode::{EpisodeMeta, PolicyRef, RECORDER_VERSION};
pub use error::CoreError;
pub use frame::{Frame, FrameSource};
pub use geometry::{Pose, check_finite};
pub use labels::{LabelSet, Segment};
pub use observation::{DepthImage, Observation, PROPRIO_CONTRACT, PROPRIO_DIM, Proprio, RgbImage};
pub use plan::{Plan, Primitive, Subgoal};
pub use sampling::{farthest_point_sample, farthest_point_sample_into};
pub use task::TaskId;
pub use text::{HashTestEncoder, TextEncoder, TextEncoderError};
