//! A rigid transform in f64 (rotation matrix + translation) and the rotation conversions the UR
//! wire format needs (axis-angle rotation vectors ⇄ quaternions).

use sadp_core::Pose;
use sadp_core::rotation::canonical_quaternion;
pub use sadp_core::rotation::{
    axis_angle_to_quaternion, matrix_to_quaternion, quaternion_to_axis_angle, quaternion_to_matrix,
};

/// A rigid transform: `p' = rotation * p + translation`. Row-major rotation matrix.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Transform {
    pub rotation: [[f64; 3]; 3],
    pub translation: [f64; 3],
}

impl Default for Transform {
    fn default() -> Self {
        Self::IDENTITY
    }
}

impl Transform {
    pub const IDENTITY: Self = Self {
        rotation: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        translation: [0.0; 3],
    };

    /// A pure translation.
    pub fn from_translation(t: [f64; 3]) -> Self {
        Self {
            translation: t,
            ..Self::IDENTITY
        }
    }

    /// From a position and a unit quaternion `[x, y, z, w]` (normalised here; zero → identity).
    pub fn from_position_quaternion(position: [f64; 3], q: [f64; 4]) -> Self {
        Self {
            rotation: quaternion_to_matrix(q),
            translation: position,
        }
    }

    /// From a [`Pose`] (position + quaternion xyzw).
    pub fn from_pose(pose: &Pose) -> Self {
        Self::from_position_quaternion(pose.position, pose.orientation)
    }

    /// To a [`Pose`]; the quaternion is in the tool-down hemisphere
    /// ([`sadp_core::rotation::canonical_quaternion`]), so a pose that moves continuously gives a
    /// quaternion that moves continuously.
    pub fn to_pose(&self) -> Pose {
        Pose {
            position: self.translation,
            orientation: canonical_quaternion(matrix_to_quaternion(&self.rotation)),
        }
    }

    /// The composition `self * other` (apply `other` first).
    pub fn mul(&self, other: &Transform) -> Transform {
        let a = &self.rotation;
        let b = &other.rotation;
        let mut r = [[0.0; 3]; 3];
        for (i, row) in r.iter_mut().enumerate() {
            for (j, v) in row.iter_mut().enumerate() {
                *v = a[i][0] * b[0][j] + a[i][1] * b[1][j] + a[i][2] * b[2][j];
            }
        }
        Transform {
            rotation: r,
            translation: self.transform_point(other.translation),
        }
    }

    /// The inverse transform.
    pub fn inverse(&self) -> Transform {
        let r = &self.rotation;
        let rt = [
            [r[0][0], r[1][0], r[2][0]],
            [r[0][1], r[1][1], r[2][1]],
            [r[0][2], r[1][2], r[2][2]],
        ];
        let t = self.translation;
        let ti = [
            -(rt[0][0] * t[0] + rt[0][1] * t[1] + rt[0][2] * t[2]),
            -(rt[1][0] * t[0] + rt[1][1] * t[1] + rt[1][2] * t[2]),
            -(rt[2][0] * t[0] + rt[2][1] * t[1] + rt[2][2] * t[2]),
        ];
        Transform {
            rotation: rt,
            translation: ti,
        }
    }

    /// Applies the rotation only.
    pub fn rotate_vector(&self, v: [f64; 3]) -> [f64; 3] {
        let r = &self.rotation;
        [
            r[0][0] * v[0] + r[0][1] * v[1] + r[0][2] * v[2],
            r[1][0] * v[0] + r[1][1] * v[1] + r[1][2] * v[2],
            r[2][0] * v[0] + r[2][1] * v[1] + r[2][2] * v[2],
        ]
    }

    /// Applies the transform to a point.
    pub fn transform_point(&self, p: [f64; 3]) -> [f64; 3] {
        let v = self.rotate_vector(p);
        [
            v[0] + self.translation[0],
            v[1] + self.translation[1],
            v[2] + self.translation[2],
        ]
    }

    /// Column `i` of the rotation: the frame's x (0), y (1) or z (2) axis in the parent frame.
    pub fn axis(&self, i: usize) -> [f64; 3] {
        let i = i.min(2);
        [
            self.rotation[0][i],
            self.rotation[1][i],
            self.rotation[2][i],
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quaternion_matrix_round_trip_and_axis_angle() {
        let q = axis_angle_to_quaternion([0.3, -1.2, 2.0]);
        let m = quaternion_to_matrix(q);
        let q2 = matrix_to_quaternion(&m);
        for i in 0..4 {
            assert!((q[i] - q2[i]).abs() < 1e-12, "{q:?} vs {q2:?}");
        }
        let rv = quaternion_to_axis_angle(q2);
        for (a, b) in rv.iter().zip([0.3, -1.2, 2.0]) {
            assert!((a - b).abs() < 1e-12);
        }
        // pi about x: gripper pointing down
        let down = axis_angle_to_quaternion([std::f64::consts::PI, 0.0, 0.0]);
        let m = quaternion_to_matrix(down);
        assert!((m[2][2] + 1.0).abs() < 1e-12);
        let back = quaternion_to_axis_angle(matrix_to_quaternion(&m));
        assert!(
            (back[0].abs() - std::f64::consts::PI).abs() < 1e-9,
            "{back:?}"
        );
    }

    #[test]
    fn inverse_composes_to_identity() {
        let t = Transform::from_position_quaternion([0.1, -0.4, 0.7], [0.2, 0.1, -0.5, 0.8]);
        let i = t.mul(&t.inverse());
        for r in 0..3 {
            for c in 0..3 {
                let e = if r == c { 1.0 } else { 0.0 };
                assert!((i.rotation[r][c] - e).abs() < 1e-12);
            }
            assert!(i.translation[r].abs() < 1e-12);
        }
    }
}
