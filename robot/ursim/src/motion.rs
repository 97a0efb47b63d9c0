//! Joint motion of the emulated arm, integrated one 2 ms cycle at a time under the UR5e's speed
//! and acceleration limits: servo tracking (servoj semantics), joint and linear moves, stops.

use sadp_robot::kinematics::{
    Transform, Ur5eKinematics, matrix_to_quaternion, quaternion_to_matrix,
};

/// UR5e joint speed limit (180°/s on every joint).
pub(crate) const MAX_JOINT_SPEED: f64 = std::f64::consts::PI;
/// Joint acceleration limit used by the emulator.
pub(crate) const MAX_JOINT_ACCEL: f64 = 40.0;
/// Rotation speed used to time the orientation part of a linear move (rad/s).
const ROT_SPEED: f64 = 1.05;

/// What the arm is doing.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum Motion {
    /// At rest, holding position.
    Hold,
    /// Decelerating to rest at `decel` rad/s².
    Stop { decel: f64 },
    /// Tracking a joint target (servoj): first-order tracking with time constant
    /// `lookahead · 100 / gain`, speed- and acceleration-limited.
    Servo {
        target: [f64; 6],
        lookahead: f64,
        gain: f64,
    },
    /// A joint-space move with a trapezoidal profile.
    MoveJ { path: Path<[f64; 6]> },
    /// A straight-line tool move with a trapezoidal profile.
    MoveL { path: Path<Transform> },
    /// Joint velocities (speedj), reached at `accel` rad/s².
    SpeedJ { qd: [f64; 6], accel: f64 },
    /// A tool twist in the base frame (speedl: m/s and rad/s), through the Jacobian; the joint
    /// rates ramp at `accel` rad/s² (the tool acceleration itself is not modelled).
    SpeedL { xd: [f64; 6], accel: f64 },
}

/// A move from `start` to `goal` along a path of `length` (rad or m), timed by a trapezoid.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Path<T> {
    start: T,
    goal: T,
    length: f64,
    v: f64,
    a: f64,
    s: f64,
    sd: f64,
}

impl<T> Path<T> {
    /// Advances the path parameter by one cycle; returns the fraction travelled.
    fn advance(&mut self, dt: f64) -> f64 {
        if self.length <= 1e-12 {
            self.s = self.length;
            return 1.0;
        }
        let remaining = self.length - self.s;
        if remaining <= self.sd * self.sd / (2.0 * self.a) + self.sd * dt {
            self.sd = (self.sd - self.a * dt).max(self.a * dt);
        } else {
            self.sd = (self.sd + self.a * dt).min(self.v);
        }
        self.s = (self.s + self.sd * dt).min(self.length);
        self.s / self.length
    }
    fn done(&self) -> bool {
        self.s >= self.length
    }
}

/// What a cycle of motion reports.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum MotionEvent {
    /// A move reached its goal.
    Arrived,
    /// A linear move left the workspace (no IK solution): the program must stop.
    IkFailed(String),
}

impl Motion {
    /// A joint move at speed `v` (rad/s) and acceleration `a` (rad/s²), clamped to the limits.
    pub(crate) fn move_j(start: [f64; 6], goal: [f64; 6], v: f64, a: f64) -> Self {
        let length = start
            .iter()
            .zip(&goal)
            .map(|(s, g)| (g - s).abs())
            .fold(0.0, f64::max);
        Motion::MoveJ {
            path: Path {
                start,
                goal,
                length,
                v: sane(v, 1.05).min(MAX_JOINT_SPEED),
                a: sane(a, 1.4).min(MAX_JOINT_ACCEL),
                s: 0.0,
                sd: 0.0,
            },
        }
    }

    /// A linear tool move at speed `v` (m/s) and acceleration `a` (m/s²).
    pub(crate) fn move_l(start: Transform, goal: Transform, v: f64, a: f64) -> Self {
        let v = sane(v, 0.25).min(3.0);
        let dp = dist(start.translation, goal.translation);
        let angle = rotation_angle(&start, &goal);
        Motion::MoveL {
            path: Path {
                start,
                goal,
                length: dp.max(angle * v / ROT_SPEED),
                v,
                a: sane(a, 1.2).min(150.0),
                s: 0.0,
                sd: 0.0,
            },
        }
    }

    /// Advances the arm one cycle of `dt` seconds.
    pub(crate) fn step(
        &mut self,
        kin: &Ur5eKinematics,
        q: &mut [f64; 6],
        qd: &mut [f64; 6],
        target_q: &mut [f64; 6],
        dt: f64,
    ) -> Option<MotionEvent> {
        let mut event = None;
        let desired: [f64; 6] = match self {
            Motion::Hold => *q,
            Motion::Stop { decel } => {
                let d = *decel * dt;
                let v: [f64; 6] = std::array::from_fn(|i| qd[i] - qd[i].clamp(-d, d));
                let next = std::array::from_fn(|i| q[i] + v[i] * dt);
                if v.iter().all(|x| *x == 0.0) {
                    *self = Motion::Hold;
                }
                next
            }
            Motion::Servo {
                target,
                lookahead,
                gain,
            } => {
                let tau = (*lookahead * 100.0 / *gain).clamp(dt, 0.5);
                std::array::from_fn(|i| q[i] + (target[i] - q[i]) * (dt / tau).min(1.0))
            }
            Motion::SpeedJ { qd: want, accel } => ramp(q, qd, want, *accel, dt),
            Motion::SpeedL { xd, accel } => ramp(q, qd, &joint_rates(kin, q, xd), *accel, dt),
            Motion::MoveJ { path } => {
                let f = path.advance(dt);
                let out =
                    std::array::from_fn(|i| path.start[i] + (path.goal[i] - path.start[i]) * f);
                if path.done() {
                    event = Some(MotionEvent::Arrived);
                }
                out
            }
            Motion::MoveL { path } => {
                let f = path.advance(dt);
                let pose = interpolate(&path.start, &path.goal, f);
                match kin.inverse_nearest(&pose, q) {
                    Ok(sol) => {
                        if path.done() {
                            event = Some(MotionEvent::Arrived);
                        }
                        sol
                    }
                    Err(e) => {
                        event = Some(MotionEvent::IkFailed(e.to_string()));
                        *q
                    }
                }
            }
        };
        *target_q = match self {
            Motion::Servo { target, .. } => *target,
            _ => desired,
        };
        // Speed and acceleration limits, per joint.
        let dv = MAX_JOINT_ACCEL * dt;
        for i in 0..6 {
            let mut v = (desired[i] - q[i]) / dt;
            if !matches!(self, Motion::Stop { .. } | Motion::Hold) {
                v = v.clamp(qd[i] - dv, qd[i] + dv);
            }
            v = v.clamp(-MAX_JOINT_SPEED, MAX_JOINT_SPEED);
            if !v.is_finite() {
                v = 0.0;
            }
            q[i] += v * dt;
            qd[i] = v;
        }
        if matches!(event, Some(MotionEvent::Arrived)) {
            *self = Motion::Hold;
            qd.iter_mut().for_each(|v| *v = 0.0);
        }
        if matches!(event, Some(MotionEvent::IkFailed(_))) {
            *self = Motion::Stop { decel: 10.0 };
        }
        event
    }
}

/// One cycle of joint rates ramping towards `want` at `accel`.
fn ramp(q: &[f64; 6], qd: &[f64; 6], want: &[f64; 6], accel: f64, dt: f64) -> [f64; 6] {
    let a = accel.clamp(0.0, MAX_JOINT_ACCEL) * dt;
    std::array::from_fn(|i| q[i] + (qd[i] + (want[i] - qd[i]).clamp(-a, a)) * dt)
}

/// Joint rates for a tool twist: damped least squares on a numeric Jacobian (λ = 0.01).
fn joint_rates(kin: &Ur5eKinematics, q: &[f64; 6], xd: &[f64; 6]) -> [f64; 6] {
    let h = 1e-6;
    let t0 = kin.forward(q);
    let mut j = [[0.0; 6]; 6]; // j[row][col]
    for c in 0..6 {
        let mut qh = *q;
        qh[c] += h;
        let t1 = kin.forward(&qh);
        // dR = R1 R0ᵀ ≈ I + [ω]× h
        let mut dr = [[0.0; 3]; 3];
        for (r, row) in dr.iter_mut().enumerate() {
            for (k, v) in row.iter_mut().enumerate() {
                *v = (0..3).map(|m| t1.rotation[r][m] * t0.rotation[k][m]).sum();
            }
        }
        let w = [
            (dr[2][1] - dr[1][2]) / (2.0 * h),
            (dr[0][2] - dr[2][0]) / (2.0 * h),
            (dr[1][0] - dr[0][1]) / (2.0 * h),
        ];
        for r in 0..3 {
            j[r][c] = (t1.translation[r] - t0.translation[r]) / h;
            j[r + 3][c] = w[r];
        }
    }
    // (J Jᵀ + λ² I) y = xd, q̇ = Jᵀ y.
    let mut a = [[0.0; 7]; 6];
    for r in 0..6 {
        for c in 0..6 {
            a[r][c] =
                (0..6).map(|k| j[r][k] * j[c][k]).sum::<f64>() + if r == c { 1e-4 } else { 0.0 };
        }
        a[r][6] = xd[r];
    }
    for col in 0..6 {
        let piv = (col..6)
            .max_by(|x, y| a[*x][col].abs().total_cmp(&a[*y][col].abs()))
            .unwrap_or(col);
        a.swap(col, piv);
        let p = a[col][col];
        if p.abs() < 1e-12 {
            return [0.0; 6];
        }
        let pivot_row = a[col];
        for (r, row) in a.iter_mut().enumerate() {
            if r != col {
                let f = row[col] / p;
                for (v, pv) in row.iter_mut().zip(&pivot_row).skip(col) {
                    *v -= f * pv;
                }
            }
        }
    }
    let y: [f64; 6] = std::array::from_fn(|r| a[r][6] / a[r][r]);
    std::array::from_fn(|c| (0..6).map(|r| j[r][c] * y[r]).sum())
}

fn sane(v: f64, default: f64) -> f64 {
    if v.is_finite() && v > 0.0 { v } else { default }
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    a.iter()
        .zip(&b)
        .map(|(x, y)| (x - y) * (x - y))
        .sum::<f64>()
        .sqrt()
}

fn rotation_angle(a: &Transform, b: &Transform) -> f64 {
    let qa = matrix_to_quaternion(&a.rotation);
    let qb = matrix_to_quaternion(&b.rotation);
    let dot: f64 = qa.iter().zip(&qb).map(|(x, y)| x * y).sum();
    2.0 * dot.abs().min(1.0).acos()
}

/// Straight-line position, slerped orientation.
fn interpolate(a: &Transform, b: &Transform, f: f64) -> Transform {
    let p = std::array::from_fn(|i| a.translation[i] + (b.translation[i] - a.translation[i]) * f);
    let qa = matrix_to_quaternion(&a.rotation);
    let mut qb = matrix_to_quaternion(&b.rotation);
    let mut dot: f64 = qa.iter().zip(&qb).map(|(x, y)| x * y).sum();
    if dot < 0.0 {
        qb = qb.map(|v| -v);
        dot = -dot;
    }
    let q: [f64; 4] = if dot > 0.9995 {
        std::array::from_fn(|i| qa[i] + (qb[i] - qa[i]) * f)
    } else {
        let theta = dot.acos();
        let (wa, wb) = (
            ((1.0 - f) * theta).sin() / theta.sin(),
            (f * theta).sin() / theta.sin(),
        );
        std::array::from_fn(|i| qa[i] * wa + qb[i] * wb)
    };
    Transform {
        rotation: quaternion_to_matrix(q),
        translation: p,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn servo_respects_speed_limit_and_converges() {
        let kin = Ur5eKinematics::new();
        let (mut q, mut qd, mut tq) = ([0.0; 6], [0.0; 6], [0.0; 6]);
        let mut m = Motion::Servo {
            target: [1.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            lookahead: 0.1,
            gain: 300.0,
        };
        for _ in 0..2000 {
            m.step(&kin, &mut q, &mut qd, &mut tq, 0.002);
            assert!(qd[0].abs() <= MAX_JOINT_SPEED + 1e-9);
        }
        assert!((q[0] - 1.0).abs() < 1e-6, "{q:?}");
    }

    #[test]
    fn speed_l_moves_the_tool_along_the_twist() {
        let kin = Ur5eKinematics::new();
        let mut q = sadp_robot::kinematics::HOME_Q;
        let (mut qd, mut tq) = ([0.0; 6], [0.0; 6]);
        let start = kin.forward(&q).translation;
        let mut m = Motion::SpeedL {
            xd: [0.0, 0.0, 0.05, 0.0, 0.0, 0.0],
            accel: 10.0,
        };
        for _ in 0..500 {
            m.step(&kin, &mut q, &mut qd, &mut tq, 0.002);
        }
        let end = kin.forward(&q).translation;
        // ~1 s at 5 cm/s straight up (less the ramp-up), no sideways drift.
        assert!(
            (end[2] - start[2] - 0.05).abs() < 2e-3,
            "{start:?} → {end:?}"
        );
        assert!((end[0] - start[0]).abs() < 1e-3 && (end[1] - start[1]).abs() < 1e-3);
    }

    #[test]
    fn move_j_arrives_exactly() {
        let kin = Ur5eKinematics::new();
        let goal = [0.3, -0.2, 0.1, 0.0, 0.5, -0.5];
        let (mut q, mut qd, mut tq) = ([0.0; 6], [0.0; 6], [0.0; 6]);
        let mut m = Motion::move_j(q, goal, 1.0, 2.0);
        let mut arrived = false;
        for _ in 0..5000 {
            if m.step(&kin, &mut q, &mut qd, &mut tq, 0.002) == Some(MotionEvent::Arrived) {
                arrived = true;
                break;
            }
        }
        assert!(arrived);
        for i in 0..6 {
            assert!((q[i] - goal[i]).abs() < 1e-9);
        }
    }
}
