//! From (robot pose, board detection) pairs to `base_T_camera`: the Tsai–Lenz solve (OpenCV, in
//! the sidecar), then our own check of its consistency. Eye-to-hand, the board is rigid on the
//! gripper, so `gripper_T_board_i = base_T_gripper_i⁻¹ · base_T_camera · camera_T_board_i` must be
//! the same for every pose (AX = XB); its spread is the residual, per pose and as an RMS.

// Index loops over parallel quaternion / xyz arrays read clearer here.
#![allow(clippy::needless_range_loop)]

use super::sidecar::{Detection, Sidecar};
use super::{CalibrationError, CalibrationSettings};
use sadp_robot::kinematics::{Transform, matrix_to_quaternion, quaternion_to_matrix};

/// One calibration pose: where the robot says the gripper (TCP) was, and what the camera saw.
#[derive(Debug, Clone, PartialEq)]
pub struct Sample {
    /// TCP pose in the robot base frame, as measured by the robot.
    pub base_t_gripper: Transform,
    /// The board detection in the image taken there.
    pub detection: Detection,
}

/// How well one pose agrees with the solved extrinsic.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseResidual {
    /// Index of the pose in the sequence.
    pub pose: usize,
    /// Distance of this pose's board-in-gripper position from the mean (mm).
    pub mm: f64,
    /// Angle of this pose's board-in-gripper rotation from the mean (degrees).
    pub deg: f64,
    /// RMS corner reprojection error of the detection (px).
    pub reprojection_px: f64,
}

/// A solved and checked eye-to-hand calibration.
#[derive(Debug, Clone, PartialEq)]
pub struct Calibration {
    /// The camera optical frame in the robot base frame.
    pub base_t_camera: Transform,
    /// The board in the gripper frame (the mean over the poses).
    pub gripper_t_board: Transform,
    /// Residual of every pose that detected the board.
    pub poses: Vec<PoseResidual>,
    /// RMS of the per-pose translation residuals (mm).
    pub residual_mm: f64,
    /// RMS of the per-pose rotation residuals (degrees).
    pub residual_deg: f64,
    /// Poses in the sequence (with or without a detection).
    pub total: usize,
}

/// Solves `base_T_camera` from `samples` and accepts it only within the limits: [`estimate`] then
/// [`Calibration::check_limits`].
pub fn solve(
    sidecar: &Sidecar,
    samples: &[Sample],
    settings: &CalibrationSettings,
) -> Result<Calibration, CalibrationError> {
    let calib = estimate(sidecar, samples, settings)?;
    calib.check_limits(settings)?;
    Ok(calib)
}

/// Solves `base_T_camera` (Tsai–Lenz) from the samples that detected the board and computes the
/// residuals, without judging them. Refuses, with a one-line error naming how many detected the
/// board, fewer usable poses than `settings.min_poses`.
pub fn estimate(
    sidecar: &Sidecar,
    samples: &[Sample],
    settings: &CalibrationSettings,
) -> Result<Calibration, CalibrationError> {
    settings.validate()?;
    let used: Vec<(usize, Transform, Transform, f64)> = samples
        .iter()
        .enumerate()
        .filter_map(|(i, s)| match &s.detection {
            Detection::Found {
                camera_t_board,
                reprojection_px,
            } => Some((i, s.base_t_gripper, *camera_t_board, *reprojection_px)),
            Detection::Missing { .. } => None,
        })
        .collect();
    if used.len() < settings.min_poses {
        return Err(CalibrationError::TooFewPoses {
            detected: used.len(),
            total: samples.len(),
            min: settings.min_poses,
        });
    }
    let grippers: Vec<Transform> = used.iter().map(|u| u.1).collect();
    let boards: Vec<Transform> = used.iter().map(|u| u.2).collect();
    let base_t_camera = sidecar.solve_tsai(&grippers, &boards)?;
    Ok(check(base_t_camera, &used, samples.len()))
}

/// The AX = XB consistency of `base_t_camera` over `(pose index, base_T_gripper,
/// camera_T_board, reprojection px)` tuples.
fn check(
    base_t_camera: Transform,
    used: &[(usize, Transform, Transform, f64)],
    total: usize,
) -> Calibration {
    let in_gripper: Vec<Transform> = used
        .iter()
        .map(|(_, g, b, _)| g.inverse().mul(&base_t_camera).mul(b))
        .collect();
    let mean = mean_transform(&in_gripper);
    let poses: Vec<PoseResidual> = used
        .iter()
        .zip(&in_gripper)
        .map(|((i, _, _, px), t)| PoseResidual {
            pose: *i,
            mm: distance(t.translation, mean.translation) * 1000.0,
            deg: rotation_angle(&mean, t).to_degrees(),
            reprojection_px: *px,
        })
        .collect();
    let rms = |f: fn(&PoseResidual) -> f64| {
        (poses.iter().map(|p| f(p).powi(2)).sum::<f64>() / poses.len().max(1) as f64).sqrt()
    };
    Calibration {
        base_t_camera,
        gripper_t_board: mean,
        residual_mm: rms(|p| p.mm),
        residual_deg: rms(|p| p.deg),
        poses,
        total,
    }
}

impl Calibration {
    /// Refuses (one line naming the residual) an RMS residual above the settings' limits.
    pub fn check_limits(&self, settings: &CalibrationSettings) -> Result<(), CalibrationError> {
        if self.residual_mm > settings.max_residual_mm
            || self.residual_deg > settings.max_residual_deg
            || !self.residual_mm.is_finite()
            || !self.residual_deg.is_finite()
        {
            return Err(CalibrationError::ResidualTooLarge {
                mm: self.residual_mm,
                deg: self.residual_deg,
                max_mm: settings.max_residual_mm,
                max_deg: settings.max_residual_deg,
                worst_pose: self.worst_pose(),
            });
        }
        Ok(())
    }

    /// The pose with the largest translation residual, if any.
    pub fn worst_pose(&self) -> Option<usize> {
        self.poses
            .iter()
            .max_by(|a, b| a.mm.total_cmp(&b.mm))
            .map(|p| p.pose)
    }
}

/// Mean of rigid transforms: mean translation, and the normalised sum of sign-aligned
/// quaternions (accurate for the small spreads a calibration has).
pub fn mean_transform(ts: &[Transform]) -> Transform {
    let Some(first) = ts.first() else {
        return Transform::IDENTITY;
    };
    let q0 = matrix_to_quaternion(&first.rotation);
    let mut q = [0.0; 4];
    let mut p = [0.0; 3];
    for t in ts {
        let qi = matrix_to_quaternion(&t.rotation);
        let s = if (0..4).map(|k| qi[k] * q0[k]).sum::<f64>() < 0.0 {
            -1.0
        } else {
            1.0
        };
        for k in 0..4 {
            q[k] += s * qi[k];
        }
        for k in 0..3 {
            p[k] += t.translation[k];
        }
    }
    let n = ts.len() as f64;
    Transform {
        rotation: quaternion_to_matrix(q),
        translation: p.map(|v| v / n),
    }
}

/// Angle (rad) of the rotation taking `a`'s orientation to `b`'s.
pub fn rotation_angle(a: &Transform, b: &Transform) -> f64 {
    let r = a.inverse().mul(b);
    let q = matrix_to_quaternion(&r.rotation);
    let s = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2]).sqrt();
    2.0 * s.atan2(q[3].abs())
}

/// Euclidean distance between two points.
pub fn distance(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}
