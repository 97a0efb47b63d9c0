//! [`DepthModel`]: what a RealSense D435 does to an ideal depth image — the one definition of the
//! simulated camera's depth noise and edge dropout (`SADP_SIM_POINTS=camera`; docs/OPERATOR.md,
//! "Target points on the simulator").
//!
//! - **Noise.** Stereo depth RMS error grows with the square of the distance (the vendor's model,
//!   Intel's D400 depth-quality white paper): `sigma(z) = z² · subpixel / (focal_px · baseline)`,
//!   with the D435's baseline of 50 mm, a subpixel accuracy of 0.08 and the focal length of its
//!   depth imagers at 640 × 480 (≈ 385 px): 1.0 mm at 0.5 m, 2.7 mm at 0.8 m, 4.2 mm at 1 m. Each
//!   valid pixel gets independent Gaussian noise of that RMS along the optical axis.
//! - **Edge dropout.** Stereo matching fails where the depth jumps (the two imagers see different
//!   surfaces there): a pixel whose depth differs from a 4-neighbour's by more than
//!   `edge_jump_m` (or whose neighbour has no depth) is invalid (0) with probability
//!   `edge_dropout`.
//!
//! Seeded: the same seed gives the same image, bit for bit.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The depth errors of a D435-like stereo camera (see the module doc).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DepthModel {
    /// Stereo baseline (m).
    pub baseline_m: f64,
    /// Subpixel accuracy of the disparity match (pixels).
    pub subpixel: f64,
    /// Focal length of the depth imagers (pixels); the error is the stereo pair's, whatever the
    /// size of the image the depth is aligned to.
    pub focal_px: f64,
    /// A depth step larger than this between 4-neighbours is a discontinuity (m).
    pub edge_jump_m: f64,
    /// Probability that a pixel at a discontinuity is invalid.
    pub edge_dropout: f64,
}

impl DepthModel {
    /// The D435 at 640 × 480: baseline 50 mm, subpixel 0.08, depth focal length 385 px, edges
    /// where the depth jumps by more than 15 mm, 90 % of them dropped.
    pub const D435: DepthModel = DepthModel {
        baseline_m: 0.05,
        subpixel: 0.08,
        focal_px: 385.0,
        edge_jump_m: 0.015,
        edge_dropout: 0.9,
    };

    /// RMS depth error at distance `z` (m).
    pub fn sigma(&self, z: f64) -> f64 {
        z * z * self.subpixel / (self.focal_px * self.baseline_m)
    }

    /// Whether pixel `i` of a `width`-wide ideal depth image lies at a depth discontinuity.
    pub fn is_edge(&self, depth: &[f32], width: usize, i: usize) -> bool {
        let z = depth[i];
        if z <= 0.0 || width == 0 {
            return false;
        }
        let (u, v) = (i % width, i / width);
        let rows = depth.len() / width;
        let neighbours = [
            (u > 0).then(|| i - 1),
            (u + 1 < width).then(|| i + 1),
            (v > 0).then(|| i - width),
            (v + 1 < rows).then(|| i + width),
        ];
        neighbours.into_iter().flatten().any(|j| {
            let n = depth[j];
            n <= 0.0 || f64::from((n - z).abs()) > self.edge_jump_m
        })
    }

    /// Applies the model to an ideal depth image of `width` columns (metres, 0 = no return),
    /// with noise drawn from `seed`: edges drop out first (judged on the ideal image), then the
    /// remaining valid pixels get their noise. A noisy depth never becomes ≤ 0 (kept at 1 mm).
    pub fn apply(&self, depth: &mut [f32], width: usize, seed: u64) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut normal = StandardNormal::default();
        let edges: Vec<bool> = (0..depth.len())
            .map(|i| self.is_edge(depth, width, i))
            .collect();
        for (z, edge) in depth.iter_mut().zip(edges) {
            if *z <= 0.0 {
                continue;
            }
            if edge && rng.random::<f64>() < self.edge_dropout {
                *z = 0.0;
                continue;
            }
            let zf = f64::from(*z);
            let noisy = zf + self.sigma(zf) * normal.draw(&mut rng);
            *z = noisy.max(0.001) as f32;
        }
    }
}

/// Draws of N(0, 1) by Box–Muller, both values of each pair used.
#[derive(Default)]
struct StandardNormal {
    spare: Option<f64>,
}

impl StandardNormal {
    fn draw(&mut self, rng: &mut ChaCha8Rng) -> f64 {
        if let Some(v) = self.spare.take() {
            return v;
        }
        let u1: f64 = rng.random::<f64>().max(f64::MIN_POSITIVE);
        let u2: f64 = rng.random::<f64>();
        let r = (-2.0 * u1.ln()).sqrt();
        let (s, c) = (std::f64::consts::TAU * u2).sin_cos();
        self.spare = Some(r * s);
        r * c
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::{Intrinsics, PinholeCamera, RenderItem};
    use crate::kinematics::Transform;
    use crate::shape::Shape;

    /// A wall facing the camera at distance `z` (a 4 m × 4 m board on the optical axis), rendered
    /// ideally and through the model: the RMS of the depth error over its interior.
    fn rms_at(z: f64, seed: u64) -> f64 {
        let cam = PinholeCamera {
            intrinsics: Intrinsics::d435_like(160, 120),
            // Optical axis along world +x, from 3 m above the table (the table stays out of view).
            extrinsics: PinholeCamera::looking_at(
                Intrinsics::d435_like(160, 120),
                [0.0, 0.0, 3.0],
                [1.0, 0.0, 3.0],
            )
            .extrinsics,
        };
        let pose = Transform::from_translation([z + 0.01, 0.0, 3.0]);
        let wall = RenderItem {
            pose,
            inverse: pose.inverse(),
            shape: Shape::Cuboid {
                half: [0.01, 2.0, 2.0],
            },
            colour: [200, 200, 200],
            id: 3,
        };
        let ideal = cam.render(&[wall], 0.0).depth.data;
        let mut noisy = ideal.clone();
        DepthModel::D435.apply(&mut noisy, 160, seed);
        let (mut sum, mut n) = (0.0, 0usize);
        for (a, b) in ideal.iter().zip(&noisy) {
            assert!(*a > 0.0, "the wall fills the image");
            assert!(
                *b > 0.0,
                "no discontinuity on a flat wall: nothing drops out"
            );
            sum += f64::from(b - a).powi(2);
            n += 1;
        }
        (sum / n as f64).sqrt()
    }

    #[test]
    fn depth_error_grows_with_the_square_of_the_distance_as_the_model_states() {
        let m = DepthModel::D435;
        // The stated figures: ~1 mm at 0.5 m, ~2.7 mm at 0.8 m, 4× from 0.5 m to 1 m.
        assert!((m.sigma(0.5) - 1.039e-3).abs() < 1e-5, "{}", m.sigma(0.5));
        assert!((m.sigma(0.8) - 2.660e-3).abs() < 1e-5, "{}", m.sigma(0.8));
        assert!((m.sigma(1.0) / m.sigma(0.5) - 4.0).abs() < 1e-9);
        // Measured on rendered frames (19 200 pixels each): within 3 % of the model.
        let (near, far) = (rms_at(0.5, 1), rms_at(1.0, 2));
        eprintln!(
            "depth RMS: {:.3} mm at 0.5 m (model {:.3}), {:.3} mm at 1.0 m (model {:.3})",
            near * 1e3,
            m.sigma(0.5) * 1e3,
            far * 1e3,
            m.sigma(1.0) * 1e3
        );
        for (z, rms) in [(0.5, near), (1.0, far)] {
            let want = m.sigma(z);
            assert!(
                (rms / want - 1.0).abs() < 0.03,
                "RMS {:.3} mm at {z} m, the model says {:.3} mm",
                rms * 1e3,
                want * 1e3
            );
        }
        assert!((far / near - 4.0).abs() < 0.25, "ratio {}", far / near);
    }

    #[test]
    fn pixels_at_depth_edges_drop_out_and_the_rest_do_not() {
        // A box on the table seen from above at an angle: its outline is a depth discontinuity.
        let k = Intrinsics::d435_like(160, 120);
        let cam = PinholeCamera::looking_at(k, [0.9, 0.0, 0.6], [0.45, 0.0, 0.0]);
        let pose = Transform::from_translation([0.45, 0.0, 0.05]);
        let item = RenderItem {
            pose,
            inverse: pose.inverse(),
            shape: Shape::Cuboid {
                half: [0.05, 0.08, 0.05],
            },
            colour: [200, 0, 0],
            id: 3,
        };
        let ideal = cam.render(&[item], 0.0).depth.data;
        let model = DepthModel::D435;
        let edges: Vec<usize> = (0..ideal.len())
            .filter(|&i| model.is_edge(&ideal, 160, i))
            .collect();
        assert!(
            edges.len() > 50,
            "the box's outline: {} pixels",
            edges.len()
        );
        let mut noisy = ideal.clone();
        model.apply(&mut noisy, 160, 7);
        let dropped = edges.iter().filter(|&&i| noisy[i] == 0.0).count();
        let rate = dropped as f64 / edges.len() as f64;
        assert!(
            (rate - model.edge_dropout).abs() < 0.08,
            "edge dropout {rate}"
        );
        let interior_dropped = (0..ideal.len())
            .filter(|i| ideal[*i] > 0.0 && !edges.contains(i) && noisy[*i] == 0.0)
            .count();
        assert_eq!(interior_dropped, 0, "only edges drop out");
        // Seeded: the same seed, the same image; another seed, another.
        let mut again = ideal.clone();
        model.apply(&mut again, 160, 7);
        assert_eq!(noisy, again);
        let mut other = ideal;
        model.apply(&mut other, 160, 8);
        assert_ne!(noisy, other);
    }
}
