//! Real-robot perception: camera sources behind [`crate::camera::Camera`] (a recorded sequence,
//! a RealSense D435 through a supervised sidecar), the eye-to-hand [`CameraExtrinsic`], and the
//! depth → base-frame target-point pipeline.

mod error;
mod extrinsic;

pub use error::PerceptionError;
pub use extrinsic::CameraExtrinsic;
