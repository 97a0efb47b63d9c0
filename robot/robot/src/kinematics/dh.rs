//! Standard Denavit–Hartenberg parameters and forward kinematics.

use super::Transform;

/// Standard DH parameters of a six-joint UR arm: `A_i = Rz(θ_i) Tz(d_i) Tx(a_i) Rx(α_i)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DhParams {
    pub d: [f64; 6],
    pub a: [f64; 6],
    pub alpha: [f64; 6],
}

const HALF_PI: f64 = std::f64::consts::FRAC_PI_2;

/// The UR5e's official DH parameters (Universal Robots, "DH parameters for calculations of
/// kinematics and dynamics").
pub const UR5E_DH: DhParams = DhParams {
    d: [0.1625, 0.0, 0.0, 0.1333, 0.0997, 0.0996],
    a: [0.0, -0.425, -0.3922, 0.0, 0.0, 0.0],
    alpha: [HALF_PI, 0.0, 0.0, HALF_PI, -HALF_PI, 0.0],
};

impl DhParams {
    /// The transform from frame `i` to frame `i + 1` for joint angle `theta` (`i` in 0..6).
    pub fn joint_transform(&self, i: usize, theta: f64) -> Transform {
        let i = i.min(5);
        let (st, ct) = theta.sin_cos();
        let (sa, ca) = self.alpha[i].sin_cos();
        let (a, d) = (self.a[i], self.d[i]);
        Transform {
            rotation: [
                [ct, -st * ca, st * sa],
                [st, ct * ca, -ct * sa],
                [0.0, sa, ca],
            ],
            translation: [a * ct, a * st, d],
        }
    }

    /// Base frame (identity) and the six link frames in the base frame; index 6 is the flange.
    pub fn link_frames(&self, q: &[f64; 6]) -> [Transform; 7] {
        let mut frames = [Transform::IDENTITY; 7];
        for i in 0..6 {
            frames[i + 1] = frames[i].mul(&self.joint_transform(i, q[i]));
        }
        frames
    }
}
