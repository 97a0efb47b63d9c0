//! Eye-to-hand calibration (paper §IV-A1: Tsai–Lenz): the camera is fixed, a chessboard is held
//! at the TCP; the arm visits planned poses ([`plan_poses`]), the camera images the board at each
//! ([`capture`]), OpenCV detects it and solves Tsai–Lenz in a Python sidecar ([`Sidecar`]), and
//! [`solve`] checks the result's AX = XB consistency itself, refusing too few poses or too large a
//! residual. The result saves as a [`CameraExtrinsic`](crate::CameraExtrinsic).
//!
//! The simulator's camera renders the board ([`render_board`], [`SimBoardCamera`]) so the whole
//! procedure is tested against a known camera pose.

mod board;
mod poses;
mod procedure;
mod sidecar;
mod solve;

pub use board::{Board, render_board};
pub use poses::{PosePlan, plan_poses, visible};
pub use procedure::{
    BoardCamera, Capture, LiveBoardCamera, MoveSettings, Progress, SIM_SERIAL, SimBoardCamera,
    capture, default_mount, detect,
};
pub use sidecar::{Detection, GrayImage, PYTHON_ENV, SIDECAR_TIMEOUT, Sidecar, to_gray};
pub use solve::{
    Calibration, PoseResidual, Sample, distance, estimate, mean_transform, rotation_angle, solve,
};

use crate::CameraExtrinsic;

/// Why a calibration failed or was refused: one line naming the value at fault.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum CalibrationError {
    /// Fewer poses showed the board than the solve needs.
    #[error(
        "calibration refused: the board was detected in only {detected} of {total} poses (need at least {min}); check that the board is in view and lit"
    )]
    TooFewPoses {
        detected: usize,
        total: usize,
        min: usize,
    },
    /// The solved extrinsic does not explain the poses well enough.
    #[error(
        "calibration refused: residual {mm:.2} mm / {deg:.3}° (RMS over the poses) exceeds the limit {max_mm} mm / {max_deg}°{}; check the board mount and the detections",
        worst_pose.map(|p| format!(" (worst: pose {p})")).unwrap_or_default()
    )]
    ResidualTooLarge {
        mm: f64,
        deg: f64,
        max_mm: f64,
        max_deg: f64,
        worst_pose: Option<usize>,
    },
    /// The OpenCV sidecar could not run or failed (python or a module missing, bad answer).
    #[error("{0}")]
    Sidecar(String),
    /// The camera failed.
    #[error("camera: {0}")]
    Camera(String),
    /// The robot failed to move or report its pose.
    #[error("robot: {0}")]
    Robot(String),
    /// No poses could be planned, or the procedure was stopped.
    #[error("calibration: {0}")]
    Planning(String),
    /// A setting is out of range.
    #[error("calibration setting {0}")]
    Settings(String),
}

/// Limits of the solve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CalibrationSettings {
    /// Fewest poses with a detected board.
    pub min_poses: usize,
    /// Largest accepted RMS translation residual (mm).
    pub max_residual_mm: f64,
    /// Largest accepted RMS rotation residual (degrees).
    pub max_residual_deg: f64,
    /// Detections with a larger RMS corner reprojection error are dropped (px).
    pub max_reprojection_px: f64,
}

impl Default for CalibrationSettings {
    fn default() -> Self {
        Self {
            min_poses: 8,
            max_residual_mm: 5.0,
            max_residual_deg: 1.0,
            max_reprojection_px: 1.0,
        }
    }
}

impl CalibrationSettings {
    /// Checks the limits (at least 3 poses; positive finite thresholds).
    pub fn validate(&self) -> Result<(), CalibrationError> {
        if self.min_poses < 3 {
            return Err(CalibrationError::Settings(format!(
                "min_poses = {} (Tsai–Lenz needs at least 3)",
                self.min_poses
            )));
        }
        for (name, v) in [
            ("max_residual_mm", self.max_residual_mm),
            ("max_residual_deg", self.max_residual_deg),
            ("max_reprojection_px", self.max_reprojection_px),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(CalibrationError::Settings(format!(
                    "{name} = {v} must be a positive number"
                )));
            }
        }
        Ok(())
    }
}

impl Calibration {
    /// The extrinsic to save for camera `serial`, dated `date` (RFC 3339 UTC).
    pub fn extrinsic(&self, serial: &str, date: &str) -> CameraExtrinsic {
        CameraExtrinsic {
            serial: serial.to_owned(),
            base_t_camera: self.base_t_camera,
            date: date.to_owned(),
            residual_mm: self.residual_mm,
            residual_deg: self.residual_deg,
        }
    }
}
