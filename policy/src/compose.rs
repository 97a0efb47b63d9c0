//! The network's chunk → absolute robot actions (docs/FORMATS.md, "Composition and the step
//! limit"): the one place the runtime turns what a bundle predicts into TCP targets, with the
//! clamp of the commanded step. Pure: no I/O, no state.

use sadp_core::rotation::{
    axis_angle_to_quaternion, canonical_quaternion, quaternion_conjugate, quaternion_multiply,
    quaternion_to_axis_angle,
};
use sadp_core::{Action, Pose};

use crate::{ActionKind, ActionSpace, PolicyError};

/// The commanded step of a composed chunk: row 0 against the observed TCP, as the network asked
/// for it and as commanded after the clamp.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
#[non_exhaustive]
pub struct FirstStep {
    /// ‖row-0 position − observed position‖ the network asked for (m).
    pub requested_m: f64,
    /// The same after the clamp (m).
    pub commanded_m: f64,
    /// Row-0 rotation angle from the observed orientation, as asked for (rad).
    pub requested_rad: f64,
    /// The same after the clamp (rad).
    pub commanded_rad: f64,
    /// The position step was shortened to the limit.
    pub position_clamped: bool,
    /// The rotation was shortened to the limit.
    pub rotation_clamped: bool,
}

impl FirstStep {
    /// Whether the clamp changed the commanded step.
    pub fn clamped(&self) -> bool {
        self.position_clamped || self.rotation_clamped
    }
}

fn norm3(v: [f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

/// Scales `v` to length `limit` when it is longer; returns (length before, length after).
fn clamp_length(v: &mut [f64; 3], limit: f64) -> (f64, f64) {
    let n = norm3(*v);
    if n > limit {
        let s = if n > 0.0 { limit / n } else { 0.0 };
        *v = v.map(|x| x * s);
        (n, limit)
    } else {
        (n, n)
    }
}

fn out_err(row: usize, e: impl std::fmt::Display) -> PolicyError {
    PolicyError::Output(format!("action chunk row {row}: {e}"))
}

/// Composes the un-normalised network chunk (`H × space.dim()` values, row-major) with the
/// observed TCP pose (of the newest observation) into `H` absolute actions in `out`, clamping
/// the commanded step (row 0) to the space's limits before later rows are chained to it.
///
/// - relative rows `[dx, dy, dz, rx, ry, rz, g]`: `pos = prev.pos + d`,
///   `q = canonical(Exp(r) · prev.q)`; `prev` is the observed TCP for row 0, then the previous
///   composed row (`chained`) or the observed TCP again;
/// - absolute rows `[x, y, z, qx, qy, qz, qw, g]`: row 0 becomes `d = a.pos − p.pos`,
///   `r = Log(a.q · p.q⁻¹)`, is clamped and composed like a relative row; rows j > 0 are the
///   network's poses (quaternion normalised, canonical hemisphere);
/// - the gripper is clamped to [0, 1].
///
/// Non-finite or zero-quaternion rows are an error naming the row; nothing is passed on.
pub fn compose_chunk(
    space: &ActionSpace,
    chunk: &[f32],
    observed: &Pose,
    out: &mut Vec<Action>,
) -> Result<FirstStep, PolicyError> {
    let a = space.dim();
    if chunk.is_empty() || !chunk.len().is_multiple_of(a) {
        return Err(PolicyError::Output(format!(
            "action chunk of {} values is not rows of {a} ({} actions)",
            chunk.len(),
            space.kind.name()
        )));
    }
    out.clear();
    let observed_q = canonical_quaternion(observed.orientation);
    let (mut prev_pos, mut prev_q) = (observed.position, observed_q);
    let mut first = FirstStep::default();
    // One row as f64 on the stack (rows are 7 or 8 values): the control loop allocates nothing.
    let mut buf = [0f64; sadp_core::ACTION_DIM];
    if a > buf.len() {
        return Err(PolicyError::Output(format!(
            "action rows of {a} values (at most {})",
            buf.len()
        )));
    }
    for (j, row) in chunk.chunks_exact(a).enumerate() {
        for (b, &x) in buf.iter_mut().zip(row) {
            *b = f64::from(x);
        }
        let v = &buf[..a];
        if let Some(i) = v.iter().position(|x| !x.is_finite()) {
            return Err(out_err(j, format!("value {i} is {}", v[i])));
        }
        let gripper = v[a - 1].clamp(0.0, 1.0);
        let (mut d, mut r) = match space.kind {
            ActionKind::Relative { .. } => ([v[0], v[1], v[2]], [v[3], v[4], v[5]]),
            ActionKind::Absolute => {
                let target = Pose::new([v[0], v[1], v[2]], [v[3], v[4], v[5], v[6]])
                    .map_err(|e| out_err(j, e))?;
                if j > 0 {
                    let tcp = Pose::new(target.position, canonical_quaternion(target.orientation))
                        .map_err(|e| out_err(j, e))?;
                    out.push(Action::new(tcp, gripper).map_err(|e| out_err(j, e))?);
                    continue;
                }
                let d = std::array::from_fn(|i| target.position[i] - observed.position[i]);
                let r = quaternion_to_axis_angle(quaternion_multiply(
                    target.orientation,
                    quaternion_conjugate(observed_q),
                ));
                (d, r)
            }
        };
        if j == 0 {
            let (req_m, cmd_m) = clamp_length(&mut d, space.step_limit_m());
            let (req_r, cmd_r) = clamp_length(&mut r, space.rotation_limit_rad());
            first = FirstStep {
                requested_m: req_m,
                commanded_m: cmd_m,
                requested_rad: req_r,
                commanded_rad: cmd_r,
                position_clamped: cmd_m < req_m,
                rotation_clamped: cmd_r < req_r,
            };
        }
        let pos = std::array::from_fn(|i| prev_pos[i] + d[i]);
        let q = canonical_quaternion(quaternion_multiply(axis_angle_to_quaternion(r), prev_q));
        let tcp = Pose::new(pos, q).map_err(|e| out_err(j, e))?;
        out.push(Action::new(tcp, gripper).map_err(|e| out_err(j, e))?);
        if matches!(space.kind, ActionKind::Relative { chained: true }) {
            (prev_pos, prev_q) = (tcp.position, tcp.orientation);
        }
    }
    Ok(first)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use sadp_core::rotation::TOOL_DOWN;

    const EPS: f64 = 1e-12;

    fn relative() -> ActionSpace {
        // Limits: 0.03 m, 0.1 rad.
        ActionSpace::new(ActionKind::Relative { chained: true }, 0.02, 0.1 / 1.5, 1.5)
    }

    fn home() -> Pose {
        Pose::new([0.4, 0.1, 0.3], TOOL_DOWN).unwrap()
    }

    fn compose(space: &ActionSpace, chunk: &[f32], p: &Pose) -> (Vec<Action>, FirstStep) {
        let mut out = Vec::new();
        let first = compose_chunk(space, chunk, p, &mut out).unwrap();
        (out, first)
    }

    fn close(a: &[f64], b: &[f64], tol: f64) -> bool {
        a.len() == b.len() && a.iter().zip(b).all(|(x, y)| (x - y).abs() <= tol)
    }

    #[test]
    fn pure_translation_adds_the_increment() {
        let (out, first) = compose(
            &relative(),
            &[0.01, -0.005, 0.002, 0.0, 0.0, 0.0, 0.7],
            &home(),
        );
        let a = out[0].to_array();
        assert!(close(&a[..3], &[0.41, 0.095, 0.302], 1e-7), "{a:?}");
        assert!(close(&a[3..7], &TOOL_DOWN, EPS), "{a:?}");
        assert!((a[7] - 0.7).abs() < 1e-7);
        assert!(!first.clamped());
        assert!(
            (first.requested_m - (0.01f64.powi(2) + 0.005f64.powi(2) + 0.002f64.powi(2)).sqrt())
                .abs()
                < 1e-7
        );
    }

    #[test]
    fn rotation_about_z_left_multiplies_in_the_base_frame() {
        // Tool down (180° about x), then 0.05 rad about base z: q = Exp(r) * q_p, by hand:
        // Exp(r) = [0, 0, sin 0.025, cos 0.025]; [0,0,s,c] * [1,0,0,0] = [c, s, 0, 0].
        let (out, first) = compose(&relative(), &[0.0, 0.0, 0.0, 0.0, 0.0, 0.05, 1.0], &home());
        let (s, c) = (0.025f64.sin(), 0.025f64.cos());
        let a = out[0].to_array();
        assert!(close(&a[3..7], &[c, s, 0.0, 0.0], 1e-7), "{a:?}");
        assert!(close(&a[..3], &[0.4, 0.1, 0.3], EPS));
        assert!((first.requested_rad - 0.05).abs() < 1e-7 && !first.rotation_clamped);
    }

    #[test]
    fn the_position_step_is_clamped_to_factor_times_max() {
        // 0.05 m along x asked for, the limit is 1.5 × 0.02 = 0.03 m.
        let (out, first) = compose(&relative(), &[0.05, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0], &home());
        assert!(close(&out[0].to_array()[..3], &[0.43, 0.1, 0.3], 1e-7));
        assert!(first.position_clamped && !first.rotation_clamped);
        assert!((first.requested_m - 0.05).abs() < 1e-7);
        assert!((first.commanded_m - 0.03).abs() < EPS);
    }

    #[test]
    fn the_rotation_is_clamped_to_factor_times_max() {
        // 0.3 rad about z asked for, the limit is 0.1 rad.
        let (out, first) = compose(&relative(), &[0.0, 0.0, 0.0, 0.0, 0.0, 0.3, 1.0], &home());
        let (s, c) = (0.05f64.sin(), 0.05f64.cos());
        assert!(close(&out[0].to_array()[3..7], &[c, s, 0.0, 0.0], 1e-7));
        assert!(first.rotation_clamped && !first.position_clamped);
        assert!((first.commanded_rad - 0.1).abs() < 1e-9);
    }

    #[test]
    fn rows_chain_from_the_clamped_row_0() {
        // Row 0 is clamped from 0.05 to 0.03 m; row 1 adds 0.01 m in y and 0.02 rad about z to
        // the clamped pose; row 2 adds 0.01 m in z. Rows after 0 are never clamped.
        let chunk = [
            0.05, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, //
            0.0, 0.01, 0.0, 0.0, 0.0, 0.02, 0.5, //
            0.0, 0.0, 0.01, 0.0, 0.0, 0.0, 2.0, //
            0.0, 0.0, 0.2, 0.0, 0.0, 0.0, -1.0,
        ];
        let (out, _) = compose(&relative(), &chunk, &home());
        assert_eq!(out.len(), 4);
        let a1 = out[1].to_array();
        assert!(close(&a1[..3], &[0.43, 0.11, 0.3], 1e-7), "{a1:?}");
        let (s, c) = (0.01f64.sin(), 0.01f64.cos());
        assert!(close(&a1[3..7], &[c, s, 0.0, 0.0], 1e-7), "{a1:?}");
        let a2 = out[2].to_array();
        assert!(close(&a2[..3], &[0.43, 0.11, 0.31], 1e-7), "{a2:?}");
        assert!(close(&a2[3..7], &a1[3..7], 1e-12));
        assert!(close(&out[3].to_array()[..3], &[0.43, 0.11, 0.51], 1e-7));
        assert_eq!(
            (out[2].gripper, out[3].gripper),
            (1.0, 0.0),
            "gripper clamped"
        );
        // Not chained: every row from the observed TCP.
        let observed = ActionSpace::new(ActionKind::Relative { chained: false }, 0.02, 0.1, 1.5);
        let (out, _) = compose(&observed, &chunk, &home());
        assert!(close(&out[2].to_array()[..3], &[0.4, 0.1, 0.31], 1e-7));
    }

    #[test]
    fn absolute_row_0_is_clamped_like_a_relative_step() {
        let space = ActionSpace::v1_default(); // 0.036 m, 0.075 rad
        let p = home();
        // Row 0: 0.1 m away in x and 0.2 rad about z; row 1 a plain pose (negated quaternion).
        let q0 = quaternion_multiply(axis_angle_to_quaternion([0.0, 0.0, 0.2]), TOOL_DOWN);
        let chunk: Vec<f32> = [
            [0.5, 0.1, 0.3, q0[0], q0[1], q0[2], q0[3], 0.2],
            [0.45, 0.12, 0.28, -1.0, 0.0, 0.0, 0.0, 1.3],
        ]
        .concat()
        .iter()
        .map(|&x| x as f32)
        .collect();
        let (out, first) = compose(&space, &chunk, &p);
        let a0 = out[0].to_array();
        assert!(close(&a0[..3], &[0.436, 0.1, 0.3], 1e-6), "{a0:?}");
        let want = quaternion_multiply(axis_angle_to_quaternion([0.0, 0.0, 0.075]), TOOL_DOWN);
        assert!(close(&a0[3..7], &want, 1e-6), "{a0:?}");
        assert!(first.position_clamped && first.rotation_clamped);
        assert!((first.requested_m - 0.1).abs() < 1e-6 && (first.requested_rad - 0.2).abs() < 1e-6);
        let a1 = out[1].to_array();
        assert!(
            close(&a1, &[0.45, 0.12, 0.28, 1.0, 0.0, 0.0, 0.0, 1.0], 1e-6),
            "{a1:?}"
        );
        // A target within the limits is passed on as it is.
        let near: Vec<f32> = [0.41f32, 0.1, 0.3, 1.0, 0.0, 0.0, 0.0, 1.0].to_vec();
        let (out, first) = compose(&space, &near, &p);
        assert!(!first.clamped());
        assert!(close(&out[0].to_array()[..3], &[0.41, 0.1, 0.3], 1e-6));
    }

    #[test]
    fn bad_chunks_are_errors_naming_the_row() {
        let mut out = Vec::new();
        let err = compose_chunk(&relative(), &[0.0; 8], &home(), &mut out).unwrap_err();
        assert!(err.to_string().contains("rows of 7"), "{err}");
        let mut chunk = [0f32; 14];
        chunk[9] = f32::NAN;
        let err = compose_chunk(&relative(), &chunk, &home(), &mut out).unwrap_err();
        assert!(err.to_string().contains("row 1"), "{err}");
        let err =
            compose_chunk(&ActionSpace::v1_default(), &[0.0; 8], &home(), &mut out).unwrap_err();
        assert!(err.to_string().contains("row 0"), "{err}");
    }

    proptest! {
        #[test]
        fn the_commanded_step_never_exceeds_the_limit(
            chunk in proptest::collection::vec(-1.0f32..1.0, 7 * 4),
            scale in 0.0f32..0.5,
            max_step in 0.001f64..0.05,
            max_rot in 0.0f64..0.2,
            absolute in any::<bool>(),
            tilt in proptest::array::uniform3(-0.5f64..0.5),
        ) {
            let p = Pose::new(
                [0.4, 0.0, 0.3],
                quaternion_multiply(axis_angle_to_quaternion(tilt), TOOL_DOWN),
            ).unwrap();
            let (space, chunk) = if absolute {
                let space = ActionSpace::new(ActionKind::Absolute, max_step, max_rot, 1.5);
                let rows: Vec<f32> = chunk.chunks_exact(7).flat_map(|r| {
                    let q = quaternion_multiply(
                        axis_angle_to_quaternion([r[3] as f64, r[4] as f64, r[5] as f64]),
                        p.orientation,
                    );
                    [0.4 + r[0] * scale, r[1] * scale, 0.3 + r[2] * scale,
                     q[0] as f32, q[1] as f32, q[2] as f32, q[3] as f32, r[6]]
                }).collect();
                (space, rows)
            } else {
                let space = ActionSpace::new(ActionKind::Relative { chained: true }, max_step, max_rot, 1.5);
                (space, chunk.iter().map(|v| v * scale).collect())
            };
            let mut out = Vec::new();
            let first = compose_chunk(&space, &chunk, &p, &mut out).unwrap();
            let a = out[0].tcp;
            let step = norm3(std::array::from_fn(|i| a.position[i] - p.position[i]));
            let rot = norm3(quaternion_to_axis_angle(quaternion_multiply(
                a.orientation,
                quaternion_conjugate(p.orientation),
            )));
            prop_assert!(step <= 1.5 * max_step * (1.0 + 1e-9) + 1e-12, "step {step}");
            prop_assert!(rot <= 1.5 * max_rot + 1e-7, "rotation {rot}");
            prop_assert!(first.commanded_m <= 1.5 * max_step * (1.0 + 1e-12));
            prop_assert!(out.iter().all(|x| (0.0..=1.0).contains(&x.gripper)));
        }
    }
}
