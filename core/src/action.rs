//! The robot action of DESIGN.md §4.1: an absolute target TCP pose plus a gripper command.

use serde::{Deserialize, Serialize};

use crate::{CoreError, Pose};

/// Number of values in an action vector: xyz + quaternion xyzw + gripper.
pub const ACTION_DIM: usize = 8;

/// Absolute target TCP pose in the base frame and a gripper command (1 = open, 0 = closed).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Action {
    pub tcp: Pose,
    pub gripper: f64,
}

impl Action {
    /// Builds an action; the gripper command must lie in `[0, 1]` and every value be finite.
    pub fn new(tcp: Pose, gripper: f64) -> Result<Self, CoreError> {
        if !gripper.is_finite() || !(0.0..=1.0).contains(&gripper) {
            return Err(CoreError::field(
                "action.gripper",
                gripper,
                "must be within [0, 1] (1 = open, 0 = closed)",
            ));
        }
        Ok(Self { tcp, gripper })
    }

    /// Parses the 8-value vector `[x, y, z, qx, qy, qz, qw, gripper]` (e.g. a policy output).
    pub fn from_slice(values: &[f64]) -> Result<Self, CoreError> {
        if values.len() != ACTION_DIM {
            return Err(CoreError::field(
                "action",
                format!("{} values", values.len()),
                format!("expected {ACTION_DIM} values (xyz, quaternion xyzw, gripper)"),
            ));
        }
        let tcp = Pose::new(
            [values[0], values[1], values[2]],
            [values[3], values[4], values[5], values[6]],
        )?;
        Self::new(tcp, values[7])
    }

    /// The 8-value vector `[x, y, z, qx, qy, qz, qw, gripper]`.
    pub fn to_array(&self) -> [f64; ACTION_DIM] {
        let p = self.tcp.to_array();
        [p[0], p[1], p[2], p[3], p[4], p[5], p[6], self.gripper]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trips_and_validates() {
        let a = Action::from_slice(&[0.4, 0.0, 0.3, 0.0, 1.0, 0.0, 0.0, 1.0]).unwrap();
        assert_eq!(Action::from_slice(&a.to_array()).unwrap(), a);
        let err = Action::from_slice(&[0.0; 7]).unwrap_err().to_string();
        assert!(err.contains("expected 8"), "{err}");
        let err = Action::from_slice(&[0.4, 0.0, 0.3, 0.0, 1.0, 0.0, 0.0, 1.5])
            .unwrap_err()
            .to_string();
        assert!(err.starts_with("action.gripper"), "{err}");
    }
}
