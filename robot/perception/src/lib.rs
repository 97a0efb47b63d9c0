//! Real-robot perception (paper §IV-A1): camera sources behind [`sadp_robot::camera::Camera`] — a
//! recorded sequence ([`ReplayCamera`], written by [`SequenceWriter`]) and a RealSense D435
//! through a supervised Python sidecar ([`RealSenseCamera`]) — the eye-to-hand
//! [`CameraExtrinsic`], and the target-point pipeline ([`CameraTargetPoints`]): depth → base-frame
//! points → workspace crop → RANSAC table removal → voxel clustering → operator pick + tracking →
//! farthest point sampling — and eye-to-hand [`calibration`] through an OpenCV sidecar. On the
//! simulator's camera ([`sadp_robot::camera`]'s cell pose and D435 depth model) the same pipeline
//! runs with [`ObjectIdSegmenter`], a stand-in for the segmentation service.
//! Configuration from environment variables is the app's (`sadp-tui`).

mod bounded;
pub mod calibration;
mod cloud;
mod cluster;
mod error;
mod extrinsic;
mod id_segmenter;
mod plane;
mod python;
mod realsense;
mod replay;
mod schemas;
mod segmenter;
mod select;
mod sequence;
mod sim_record;
mod target;

pub use cloud::{PixelCloud, WorkspaceBox, depth_to_base_points};
pub use cluster::{Cluster, ClusterParams, cluster_cloud};
pub use error::PerceptionError;
pub use extrinsic::CameraExtrinsic;
pub use id_segmenter::{ObjectIdLookup, ObjectIdSegmenter, simulated_camera_points};
pub use plane::{Plane, PlaneFit, fit_table_plane, remove_plane};
pub use python::default_python;
pub use realsense::{RealSenseCamera, RealSenseConfig};
pub use replay::{Playback, ReplayCamera};
pub use segmenter::HttpSegmenter;
pub use select::{ClusterSummary, TargetSegmenter, TargetTracker};
pub use sequence::{RecordedSequence, SequenceWriter, read_sequence};
pub use sim_record::record_sequence;
pub use target::{
    CameraPose, CameraTargetPoints, PerceptionConfig, PerceptionHandle, PerceptionListing,
    PerceptionView, Segmentation, segment_frame,
};

#[cfg(test)]
mod tests;
