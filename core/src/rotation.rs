//! Rotation conversions in f64 (quaternions `[x, y, z, w]`, rotation matrices, rotation vectors)
//! and the quaternion hemisphere convention every proprio and action quaternion follows.
//!
//! A quaternion and its negation are the same rotation. A convention of `w >= 0` flips the sign
//! whenever `w` crosses 0, which is exactly where a tool pointing straight down sits (180° about
//! x: `[1, 0, 0, 0]`): recorded TCP quaternions jumped between `qx = +1` and `qx = -1` between
//! consecutive frames. [`canonical_quaternion`] instead picks the sign nearer [`TOOL_DOWN`]; it is
//! continuous for every orientation less than 180° away from tool-down, i.e. everywhere a
//! manipulator works.

/// The reference of the quaternion hemisphere: the tool pointing straight down (180° about x).
pub const TOOL_DOWN: [f64; 4] = [1.0, 0.0, 0.0, 0.0];

const IDENTITY_ROTATION: [[f64; 3]; 3] = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];

/// `q` or `-q`, whichever has a non-negative dot product with [`TOOL_DOWN`] (i.e. `qx >= 0`);
/// at exactly 180° from tool-down (`qx == 0`) the one with `w >= 0`. The trainer applies the same
/// rule (`train/sadp_train/rotation.py`).
pub fn canonical_quaternion(q: [f64; 4]) -> [f64; 4] {
    let d = q[0] * TOOL_DOWN[0] + q[1] * TOOL_DOWN[1] + q[2] * TOOL_DOWN[2] + q[3] * TOOL_DOWN[3];
    let flip = if d.abs() > 1e-12 { d < 0.0 } else { q[3] < 0.0 };
    if flip { q.map(|v| -v) } else { q }
}

/// The Hamilton product `a * b` (apply `b` first), both `[x, y, z, w]`.
pub fn quaternion_multiply(a: [f64; 4], b: [f64; 4]) -> [f64; 4] {
    let [ax, ay, az, aw] = a;
    let [bx, by, bz, bw] = b;
    [
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    ]
}

/// The inverse of a unit quaternion.
pub fn quaternion_conjugate(q: [f64; 4]) -> [f64; 4] {
    [-q[0], -q[1], -q[2], q[3]]
}

/// Rotation matrix of a quaternion `[x, y, z, w]` (normalised first; a zero quaternion gives the
/// identity).
pub fn quaternion_to_matrix(q: [f64; 4]) -> [[f64; 3]; 3] {
    let n = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
    if !n.is_finite() || n <= 1e-12 {
        return IDENTITY_ROTATION;
    }
    let [x, y, z, w] = q.map(|v| v / n);
    [
        [
            1.0 - 2.0 * (y * y + z * z),
            2.0 * (x * y - z * w),
            2.0 * (x * z + y * w),
        ],
        [
            2.0 * (x * y + z * w),
            1.0 - 2.0 * (x * x + z * z),
            2.0 * (y * z - x * w),
        ],
        [
            2.0 * (x * z - y * w),
            2.0 * (y * z + x * w),
            1.0 - 2.0 * (x * x + y * y),
        ],
    ]
}

/// Unit quaternion `[x, y, z, w]` (with `w >= 0`) of a rotation matrix (Shepperd's method).
pub fn matrix_to_quaternion(m: &[[f64; 3]; 3]) -> [f64; 4] {
    let tr = m[0][0] + m[1][1] + m[2][2];
    let q = if tr > 0.0 {
        let s = (tr + 1.0).sqrt() * 2.0;
        [
            (m[2][1] - m[1][2]) / s,
            (m[0][2] - m[2][0]) / s,
            (m[1][0] - m[0][1]) / s,
            0.25 * s,
        ]
    } else if m[0][0] > m[1][1] && m[0][0] > m[2][2] {
        let s = (1.0 + m[0][0] - m[1][1] - m[2][2]).max(0.0).sqrt() * 2.0;
        [
            0.25 * s,
            (m[0][1] + m[1][0]) / s,
            (m[0][2] + m[2][0]) / s,
            (m[2][1] - m[1][2]) / s,
        ]
    } else if m[1][1] > m[2][2] {
        let s = (1.0 + m[1][1] - m[0][0] - m[2][2]).max(0.0).sqrt() * 2.0;
        [
            (m[0][1] + m[1][0]) / s,
            0.25 * s,
            (m[1][2] + m[2][1]) / s,
            (m[0][2] - m[2][0]) / s,
        ]
    } else {
        let s = (1.0 + m[2][2] - m[0][0] - m[1][1]).max(0.0).sqrt() * 2.0;
        [
            (m[0][2] + m[2][0]) / s,
            (m[1][2] + m[2][1]) / s,
            0.25 * s,
            (m[1][0] - m[0][1]) / s,
        ]
    };
    let n = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
    if !n.is_finite() || n <= 1e-12 {
        return [0.0, 0.0, 0.0, 1.0];
    }
    let sign = if q[3] < 0.0 { -1.0 } else { 1.0 };
    q.map(|v| sign * v / n)
}

/// Quaternion `[x, y, z, w]` of a UR rotation vector (axis × angle in radians).
pub fn axis_angle_to_quaternion(rv: [f64; 3]) -> [f64; 4] {
    let angle = (rv[0] * rv[0] + rv[1] * rv[1] + rv[2] * rv[2]).sqrt();
    if !angle.is_finite() || angle < 1e-12 {
        return [0.0, 0.0, 0.0, 1.0];
    }
    let s = (angle / 2.0).sin() / angle;
    [rv[0] * s, rv[1] * s, rv[2] * s, (angle / 2.0).cos()]
}

/// UR rotation vector (axis × angle, angle in `[0, π]`) of a quaternion `[x, y, z, w]`.
pub fn quaternion_to_axis_angle(q: [f64; 4]) -> [f64; 3] {
    let n = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
    if !n.is_finite() || n <= 1e-12 {
        return [0.0; 3];
    }
    let sign = if q[3] < 0.0 { -1.0 } else { 1.0 };
    let [x, y, z, w] = q.map(|v| sign * v / n);
    let s = (x * x + y * y + z * z).sqrt();
    if s < 1e-15 {
        return [0.0; 3];
    }
    let angle = 2.0 * s.atan2(w);
    [x / s * angle, y / s * angle, z / s * angle]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn canonical_hemisphere_is_continuous_through_w_zero() {
        // Tool-down and a tiny tilt either way around w = 0: a w >= 0 rule flips qx there.
        for w in [-1e-9, 0.0, 1e-9, -0.05, 0.05] {
            let q = canonical_quaternion([-1.0, 0.0, 0.0, w]);
            assert!(q[0] > 0.0, "{q:?}");
            assert!((q[3] + w).abs() < 1e-15, "{q:?}");
        }
        assert_eq!(canonical_quaternion(TOOL_DOWN), TOOL_DOWN);
        // 180° from tool-down (identity): qx = 0, falls back to w >= 0.
        assert_eq!(
            canonical_quaternion([0.0, 0.0, 0.0, -1.0]),
            [0.0, 0.0, 0.0, 1.0]
        );
    }

    #[test]
    fn multiply_and_conjugate_compose_rotations() {
        let a = axis_angle_to_quaternion([0.0, 0.0, 0.3]);
        let b = axis_angle_to_quaternion([0.0, 0.0, 0.2]);
        let ab = quaternion_to_axis_angle(quaternion_multiply(a, b));
        assert!((ab[2] - 0.5).abs() < 1e-12, "{ab:?}");
        let id = quaternion_multiply(a, quaternion_conjugate(a));
        assert!((id[3] - 1.0).abs() < 1e-12 && id[0].abs() < 1e-12);
    }
}
