//! UR5e kinematics: forward kinematics from the standard DH parameters and the analytic inverse
//! (Hawkins, "Analytic inverse kinematics for the Universal Robots UR-5/UR-10 arms"; the same
//! decomposition as ros-industrial `ur_kinematics/src/ur_kin.cpp`), with a configurable tool
//! offset (TCP relative to the flange).
//!
//! Frames: the base frame is the standard-DH frame 0 (z up through joint 1), and the flange is DH
//! frame 6 (z out of the tool flange). `q = 0` puts the flange at (−0.8172, −0.2329, 0.0628).
//! Joint limits are the UR5e's ±2π on every joint.

mod dh;
mod ik;
mod transform;

pub use dh::{DhParams, UR5E_DH};
pub use transform::{
    Transform, axis_angle_to_quaternion, matrix_to_quaternion, quaternion_to_axis_angle,
    quaternion_to_matrix,
};

/// Joint position limit of every UR5e joint (±2π rad).
pub const JOINT_LIMIT: f64 = 2.0 * std::f64::consts::PI;

/// Why inverse kinematics found no solution. Never NaN: a pose either has a solution or this.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum KinematicsError {
    #[error("pose {field} is not finite: {value:?}")]
    NotFinite {
        field: &'static str,
        value: Vec<f64>,
    },
    #[error("TCP position {position:?} is out of reach of the UR5e ({reason})")]
    Unreachable {
        position: [f64; 3],
        reason: &'static str,
    },
}

/// UR5e forward and inverse kinematics with a tool offset (flange → TCP).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ur5eKinematics {
    dh: DhParams,
    tool: Transform,
}

impl Default for Ur5eKinematics {
    fn default() -> Self {
        Self::new()
    }
}

impl Ur5eKinematics {
    /// The UR5e with the TCP at the flange.
    pub fn new() -> Self {
        Self {
            dh: UR5E_DH,
            tool: Transform::IDENTITY,
        }
    }

    /// The same arm with the TCP at `tool` relative to the flange (e.g. a gripper's fingertip
    /// centre: `Transform::from_translation([0.0, 0.0, 0.15])`).
    pub fn with_tool(mut self, tool: Transform) -> Self {
        self.tool = tool;
        self
    }

    /// The tool offset (flange → TCP).
    pub fn tool(&self) -> Transform {
        self.tool
    }

    /// The DH parameters.
    pub fn dh(&self) -> &DhParams {
        &self.dh
    }

    /// Flange pose in the base frame.
    pub fn forward_flange(&self, q: &[f64; 6]) -> Transform {
        self.dh.link_frames(q)[6]
    }

    /// TCP pose in the base frame (flange × tool offset).
    pub fn forward(&self, q: &[f64; 6]) -> Transform {
        self.forward_flange(q).mul(&self.tool)
    }

    /// The base frame and the six DH link frames (index 6 = flange), in the base frame.
    pub fn link_frames(&self, q: &[f64; 6]) -> [Transform; 7] {
        self.dh.link_frames(q)
    }

    /// All inverse-kinematics solutions (up to 8) for a TCP pose, each joint wrapped into
    /// `(−π, π]`. Errors when the pose is not finite or out of reach.
    pub fn inverse_all(&self, tcp: &Transform) -> Result<Vec<[f64; 6]>, KinematicsError> {
        check_transform(tcp)?;
        let flange = tcp.mul(&self.tool.inverse());
        ik::solve(&self.dh, &flange, 0.0)
    }

    /// The inverse-kinematics solution nearest `current` (sum of squared joint differences), each
    /// joint shifted by ±2π where that brings it closer to `current` within the ±2π limits.
    pub fn inverse_nearest(
        &self,
        tcp: &Transform,
        current: &[f64; 6],
    ) -> Result<[f64; 6], KinematicsError> {
        check_transform(tcp)?;
        let flange = tcp.mul(&self.tool.inverse());
        let sols = ik::solve(&self.dh, &flange, current[5])?;
        let mut best: Option<([f64; 6], f64)> = None;
        for s in sols {
            let s = nearest_equivalent(&s, current);
            let d: f64 = s.iter().zip(current).map(|(a, b)| (a - b) * (a - b)).sum();
            if best.is_none_or(|(_, bd)| d < bd) {
                best = Some((s, d));
            }
        }
        best.map(|(s, _)| s).ok_or(KinematicsError::Unreachable {
            position: tcp.translation,
            reason: "no inverse-kinematics solution",
        })
    }
}

/// Shifts each joint of `q` by a multiple of 2π to lie nearest `reference`, within ±2π.
pub fn nearest_equivalent(q: &[f64; 6], reference: &[f64; 6]) -> [f64; 6] {
    let tau = 2.0 * std::f64::consts::PI;
    let mut out = *q;
    for (v, r) in out.iter_mut().zip(reference) {
        let mut best = *v;
        for k in [-2.0, -1.0, 0.0, 1.0, 2.0] {
            let c = *v + k * tau;
            if c.abs() <= JOINT_LIMIT + 1e-12 && (c - r).abs() < (best - r).abs() {
                best = c;
            }
        }
        *v = best;
    }
    out
}

fn check_transform(t: &Transform) -> Result<(), KinematicsError> {
    if t.translation.iter().any(|v| !v.is_finite()) {
        return Err(KinematicsError::NotFinite {
            field: "translation",
            value: t.translation.to_vec(),
        });
    }
    let flat: Vec<f64> = t.rotation.iter().flatten().copied().collect();
    if flat.iter().any(|v| !v.is_finite()) {
        return Err(KinematicsError::NotFinite {
            field: "rotation",
            value: flat,
        });
    }
    Ok(())
}

/// The UR5e's default start joints (the driver's `reset`, the emulator's boot pose): elbow up,
/// tool pointing down, in front of the base.
pub const HOME_Q: [f64; 6] = [
    0.0,
    -std::f64::consts::FRAC_PI_2,
    std::f64::consts::FRAC_PI_2,
    -std::f64::consts::FRAC_PI_2,
    -std::f64::consts::FRAC_PI_2,
    0.0,
];
