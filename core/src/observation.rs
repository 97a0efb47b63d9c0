//! What a robot reports each control step (DESIGN.md §4.1).

use serde::{Deserialize, Serialize};

use crate::{CoreError, Pose, check_finite};

/// Length of the proprio vector for the UR5e and the simulator: joint positions (6), joint
/// velocities (6), TCP pose (xyz + quaternion xyzw, 7), gripper opening (1).
pub const PROPRIO_DIM: usize = 20;

/// Name of the observation contract's proprio (`observation.proprio` in bundles): joint
/// velocities are the joint displacement over the last control step divided by the 0.1 s
/// control period, built by `sadp_robot::ProprioBuilder` for every backend.
pub const PROPRIO_CONTRACT: &str = "sadp-proprio-1";

/// Robot state of a UR5e-like arm with a parallel gripper.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Proprio {
    pub joint_positions: [f64; 6],
    pub joint_velocities: [f64; 6],
    pub tcp: Pose,
    /// Gripper opening, 0 = closed, 1 = fully open.
    pub gripper: f64,
}

impl Proprio {
    /// The 20-value vector in the order of [`PROPRIO_DIM`].
    pub fn to_vec(&self) -> Vec<f32> {
        let mut v = Vec::with_capacity(PROPRIO_DIM);
        v.extend(self.joint_positions.iter().map(|&x| x as f32));
        v.extend(self.joint_velocities.iter().map(|&x| x as f32));
        v.extend(self.tcp.to_array().iter().map(|&x| x as f32));
        v.push(self.gripper as f32);
        v
    }

    /// Checks every value is finite (an observation must never carry NaN).
    pub fn validate(&self) -> Result<(), CoreError> {
        check_finite("proprio.joint_positions", &self.joint_positions)?;
        check_finite("proprio.joint_velocities", &self.joint_velocities)?;
        check_finite("proprio.tcp", &self.tcp.to_array())?;
        check_finite("proprio.gripper", &[self.gripper])
    }
}

/// An 8-bit RGB image, row-major, `width * height * 3` bytes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RgbImage {
    pub width: u32,
    pub height: u32,
    pub data: Vec<u8>,
}

/// A depth image in metres, row-major; 0 or non-finite means no return.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DepthImage {
    pub width: u32,
    pub height: u32,
    pub data: Vec<f32>,
}

/// One observation: robot state, the target objects' points (world frame, metres, before
/// sampling) and, optionally, camera images.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Observation {
    /// Time of the observation in seconds (from the injected clock).
    pub t: f64,
    pub proprio: Proprio,
    pub target_points: Vec<[f32; 3]>,
    pub rgb: Option<RgbImage>,
    pub depth: Option<DepthImage>,
}

impl Observation {
    /// Checks the invariants: finite state and points, images of the size they claim.
    pub fn validate(&self) -> Result<(), CoreError> {
        check_finite("observation.t", &[self.t])?;
        self.proprio.validate()?;
        if let Some(i) = self
            .target_points
            .iter()
            .position(|p| p.iter().any(|v| !v.is_finite()))
        {
            return Err(CoreError::field(
                format!("observation.target_points[{i}]"),
                format!("{:?}", self.target_points[i]),
                "must be finite",
            ));
        }
        if let Some(img) = &self.rgb {
            let expected = img.width as usize * img.height as usize * 3;
            if img.data.len() != expected {
                return Err(CoreError::field(
                    "observation.rgb.data",
                    img.data.len(),
                    format!(
                        "expected {expected} bytes for {}x{} RGB",
                        img.width, img.height
                    ),
                ));
            }
        }
        if let Some(img) = &self.depth {
            let expected = img.width as usize * img.height as usize;
            if img.data.len() != expected {
                return Err(CoreError::field(
                    "observation.depth.data",
                    img.data.len(),
                    format!(
                        "expected {expected} values for {}x{} depth",
                        img.width, img.height
                    ),
                ));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn proprio() -> Proprio {
        Proprio {
            joint_positions: [0.0; 6],
            joint_velocities: [0.0; 6],
            tcp: Pose::IDENTITY,
            gripper: 1.0,
        }
    }

    #[test]
    fn proprio_vector_has_twenty_values_in_order() {
        let v = proprio().to_vec();
        assert_eq!(v.len(), PROPRIO_DIM);
        assert_eq!(v[18], 1.0); // qw
        assert_eq!(v[19], 1.0); // gripper
    }

    #[test]
    fn nan_point_is_named() {
        let obs = Observation {
            t: 0.0,
            proprio: proprio(),
            target_points: vec![[0.0; 3], [0.0, f32::NAN, 0.0]],
            rgb: None,
            depth: None,
        };
        let err = obs.validate().unwrap_err().to_string();
        assert!(err.contains("target_points[1]"), "{err}");
    }
}
