//! Poses in the robot base (world) frame.

use serde::{Deserialize, Serialize};

use crate::CoreError;

/// Checks that every value is finite; the error names `field[i]` and the value.
pub fn check_finite(field: &str, values: &[f64]) -> Result<(), CoreError> {
    match values.iter().position(|v| !v.is_finite()) {
        Some(i) => Err(CoreError::field(
            format!("{field}[{i}]"),
            values[i],
            "must be finite",
        )),
        None => Ok(()),
    }
}

/// A rigid pose: position in metres and orientation as a unit quaternion in `xyzw` order.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    pub position: [f64; 3],
    /// Unit quaternion, `[x, y, z, w]`.
    pub orientation: [f64; 4],
}

impl Pose {
    pub const IDENTITY: Self = Self {
        position: [0.0; 3],
        orientation: [0.0, 0.0, 0.0, 1.0],
    };

    /// Builds a pose, normalising the quaternion. Rejects non-finite values and a zero quaternion.
    pub fn new(position: [f64; 3], orientation: [f64; 4]) -> Result<Self, CoreError> {
        check_finite("pose.position", &position)?;
        check_finite("pose.orientation", &orientation)?;
        let norm = orientation.iter().map(|v| v * v).sum::<f64>().sqrt();
        if norm < 1e-9 {
            return Err(CoreError::field(
                "pose.orientation",
                format!("{orientation:?}"),
                "quaternion must not be zero",
            ));
        }
        Ok(Self {
            position,
            orientation: orientation.map(|v| v / norm),
        })
    }

    /// `[x, y, z, qx, qy, qz, qw]`.
    pub fn to_array(&self) -> [f64; 7] {
        let [x, y, z] = self.position;
        let [qx, qy, qz, qw] = self.orientation;
        [x, y, z, qx, qy, qz, qw]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pose_normalises_quaternion_and_rejects_nan() {
        let p = Pose::new([0.1, 0.2, 0.3], [0.0, 0.0, 0.0, 2.0]).unwrap();
        assert_eq!(p.orientation, [0.0, 0.0, 0.0, 1.0]);
        let err = Pose::new([f64::NAN, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]).unwrap_err();
        assert!(err.to_string().contains("pose.position[0]"), "{err}");
        let err = Pose::new([0.0; 3], [0.0; 4]).unwrap_err();
        assert!(err.to_string().contains("zero"), "{err}");
    }
}
