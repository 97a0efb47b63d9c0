//! Analytic inverse kinematics of a UR arm (Hawkins' decomposition, as in ros-industrial
//! `ur_kin.cpp`): θ1 from the wrist-centre offset, θ5 from the flange offset along joint 2's axis,
//! θ6 from the flange orientation, then a planar two-link problem for θ2, θ3 and θ4.

use std::f64::consts::PI;

use super::{DhParams, KinematicsError, Transform};

/// Tolerance on `|cos| <= 1` before a branch counts as out of reach (numerical slack at the
/// workspace boundary).
const ACOS_SLACK: f64 = 1e-9;
/// Below this `|sin θ5|` the wrist is singular (joint 4 and 6 axes aligned): θ6 takes the
/// reference value and θ4 absorbs the rest.
const WRIST_SINGULAR: f64 = 1e-10;
/// A solution is accepted only when its forward kinematics reproduces the target this closely.
const VERIFY_TOL: f64 = 1e-7;

/// All solutions for a flange pose, joints wrapped into (−π, π]. `q6_ref` is used for θ6 at a
/// wrist singularity.
pub(super) fn solve(
    dh: &DhParams,
    flange: &Transform,
    q6_ref: f64,
) -> Result<Vec<[f64; 6]>, KinematicsError> {
    let unreachable = |reason| KinematicsError::Unreachable {
        position: flange.translation,
        reason,
    };
    let (d4, d6) = (dh.d[3], dh.d[5]);
    let (a2, a3) = (dh.a[1], dh.a[2]);
    let p = flange.translation;
    let z6 = flange.axis(2);
    // Wrist centre (frame 5 origin).
    let p05 = [p[0] - d6 * z6[0], p[1] - d6 * z6[1], p[2] - d6 * z6[2]];
    let r = p05[0].hypot(p05[1]);
    if r < d4.abs() {
        return Err(unreachable("wrist centre too close to the base axis"));
    }
    let phi = p05[1].atan2(p05[0]);
    let psi = (d4 / r).clamp(-1.0, 1.0).asin();
    let theta1 = [phi + psi, phi + PI - psi];

    let mut out = Vec::with_capacity(8);
    let mut reason = "no branch of the planar arm reaches the wrist";
    for t1 in theta1 {
        let (s1, c1) = t1.sin_cos();
        let c5 = (p[0] * s1 - p[1] * c1 - d4) / d6;
        if c5.abs() > 1.0 + ACOS_SLACK {
            reason = "flange offset along joint 2's axis out of range";
            continue;
        }
        let t5a = c5.clamp(-1.0, 1.0).acos();
        for t5 in [t5a, -t5a] {
            let s5 = t5.sin();
            let x6 = flange.axis(0);
            let y6 = flange.axis(1);
            let t6 = if s5.abs() < WRIST_SINGULAR {
                q6_ref
            } else {
                let xz = x6[0] * s1 - x6[1] * c1;
                let yz = y6[0] * s1 - y6[1] * c1;
                (-yz / s5).atan2(xz / s5)
            };
            // Planar problem in frame 1: T14 = A1⁻¹ · T06 · A6⁻¹ · A5⁻¹.
            let t14 = dh
                .joint_transform(0, t1)
                .inverse()
                .mul(flange)
                .mul(&dh.joint_transform(5, t6).inverse())
                .mul(&dh.joint_transform(4, t5).inverse());
            let (x, y) = (t14.translation[0], t14.translation[1]);
            let c3 = (x * x + y * y - a2 * a2 - a3 * a3) / (2.0 * a2 * a3);
            if c3.abs() > 1.0 + ACOS_SLACK {
                continue;
            }
            let t3a = c3.clamp(-1.0, 1.0).acos();
            for t3 in [t3a, -t3a] {
                let (s3, c3) = t3.sin_cos();
                let t2 = y.atan2(x) - (a3 * s3).atan2(a2 + a3 * c3);
                let t23 = dh.joint_transform(1, t2).mul(&dh.joint_transform(2, t3));
                let t34 = t23.inverse().mul(&t14);
                let t4 = t34.rotation[1][0].atan2(t34.rotation[0][0]);
                let q = [t1, t2, t3, t4, t5, t6].map(wrap);
                if q.iter().all(|v| v.is_finite()) && verify(dh, &q, flange) {
                    out.push(q);
                }
            }
        }
    }
    if out.is_empty() {
        return Err(unreachable(reason));
    }
    Ok(out)
}

fn verify(dh: &DhParams, q: &[f64; 6], target: &Transform) -> bool {
    let got = dh.link_frames(q)[6];
    let dp = got
        .translation
        .iter()
        .zip(target.translation)
        .all(|(a, b)| (a - b).abs() < VERIFY_TOL);
    let dr = got
        .rotation
        .iter()
        .flatten()
        .zip(target.rotation.iter().flatten())
        .all(|(a, b)| (a - b).abs() < VERIFY_TOL * 10.0);
    dp && dr
}

/// Wraps an angle into (−π, π].
fn wrap(a: f64) -> f64 {
    let mut v = a % (2.0 * PI);
    if v > PI {
        v -= 2.0 * PI;
    } else if v <= -PI {
        v += 2.0 * PI;
    }
    v
}
