//! The table plane: RANSAC over a deterministic subsample, refined by least squares on its
//! inliers, then removal of the points on or under it.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::cloud::PixelCloud;

/// A plane `n · p = d` with unit normal `n` pointing up (away from under the table).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plane {
    pub normal: [f32; 3],
    pub offset: f32,
    /// RMS distance of the inliers from the plane (m): the depth noise on the table.
    pub noise: f32,
}

impl Plane {
    /// Signed height of `p` above the plane.
    pub fn height(&self, p: [f32; 3]) -> f32 {
        self.normal[0] * p[0] + self.normal[1] * p[1] + self.normal[2] * p[2] - self.offset
    }
}

/// RANSAC settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlaneFit {
    /// Inlier distance (m).
    pub threshold: f32,
    pub iterations: usize,
    /// Points the hypotheses are scored on.
    pub sample: usize,
    /// Largest tilt of the table normal from base z (degrees): the calibration puts the table
    /// roughly level, so steep planes (a box side) are never the table.
    pub max_tilt_deg: f32,
    /// Smallest removal band (m): points are removed up to `3 × noise` above the plane, clamped
    /// to `[min_threshold, threshold]` (so noise-free depth keeps the objects' lowest millimetres).
    pub min_threshold: f32,
}

impl PlaneFit {
    /// The height below which points count as table for a fitted `plane`.
    pub fn removal_band(&self, plane: &Plane) -> f32 {
        (3.0 * plane.noise).clamp(self.min_threshold, self.threshold.max(self.min_threshold))
    }
}

impl Default for PlaneFit {
    fn default() -> Self {
        Self {
            threshold: 0.006,
            iterations: 80,
            sample: 2000,
            max_tilt_deg: 20.0,
            min_threshold: 0.002,
        }
    }
}

fn sub(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn cross(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// Fits the dominant near-level plane; `None` with fewer than 3 points or no level hypothesis.
pub fn fit_table_plane(points: &[[f32; 3]], fit: &PlaneFit, seed: u64) -> Option<Plane> {
    if points.len() < 3 {
        return None;
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let step = (points.len() / fit.sample.max(1)).max(1);
    let sample: Vec<[f32; 3]> = points.iter().step_by(step).copied().collect();
    let min_nz = fit.max_tilt_deg.to_radians().cos();
    let mut best: Option<(usize, Plane)> = None;
    for _ in 0..fit.iterations {
        let [a, b, c] = [0; 3].map(|_| sample[rng.random_range(0..sample.len())]);
        let mut n = cross(sub(b, a), sub(c, a));
        let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
        if len.is_nan() || len <= 1e-9 {
            continue;
        }
        n = n.map(|v| v / len);
        if n[2] < 0.0 {
            n = n.map(|v| -v);
        }
        if n[2] < min_nz {
            continue;
        }
        let plane = Plane {
            normal: n,
            offset: n[0] * a[0] + n[1] * a[1] + n[2] * a[2],
            noise: 0.0,
        };
        let inliers = sample
            .iter()
            .filter(|p| plane.height(**p).abs() <= fit.threshold)
            .count();
        if best.is_none_or(|(k, _)| inliers > k) {
            best = Some((inliers, plane));
        }
    }
    let (_, plane) = best?;
    let mut plane = refine(points, plane, fit.threshold).unwrap_or(plane);
    let (mut sq, mut n) = (0.0f64, 0usize);
    for p in points {
        let h = plane.height(*p);
        if h.abs() <= fit.threshold {
            sq += f64::from(h * h);
            n += 1;
        }
    }
    plane.noise = (sq / n.max(1) as f64).sqrt() as f32;
    Some(plane)
}

/// Least-squares `z = a x + b y + c` over the inliers of `plane` (the table is near level).
fn refine(points: &[[f32; 3]], plane: Plane, threshold: f32) -> Option<Plane> {
    let mut m = [[0.0f64; 3]; 3];
    let mut v = [0.0f64; 3];
    let mut n = 0usize;
    for p in points
        .iter()
        .filter(|p| plane.height(**p).abs() <= threshold)
    {
        let r = [f64::from(p[0]), f64::from(p[1]), 1.0];
        for i in 0..3 {
            for j in 0..3 {
                m[i][j] += r[i] * r[j];
            }
            v[i] += r[i] * f64::from(p[2]);
        }
        n += 1;
    }
    if n < 3 {
        return None;
    }
    let [a, b, c] = solve3(m, v)?;
    let len = (a * a + b * b + 1.0).sqrt();
    let normal = [(-a / len) as f32, (-b / len) as f32, (1.0 / len) as f32];
    Some(Plane {
        normal,
        offset: (c / len) as f32,
        noise: 0.0,
    })
}

#[allow(clippy::needless_range_loop)]
fn solve3(m: [[f64; 3]; 3], v: [f64; 3]) -> Option<[f64; 3]> {
    let det = |m: &[[f64; 3]; 3]| {
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
            - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    };
    let d = det(&m);
    if d.abs() < 1e-12 {
        return None;
    }
    let mut out = [0.0; 3];
    for k in 0..3 {
        let mut mk = m;
        for r in 0..3 {
            mk[r][k] = v[r];
        }
        out[k] = det(&mk) / d;
    }
    out.iter().all(|x| x.is_finite()).then_some(out)
}

/// Keeps the points higher than `threshold` above the plane.
pub fn remove_plane(cloud: &mut PixelCloud, plane: &Plane, threshold: f32) {
    let mut k = 0;
    for i in 0..cloud.points.len() {
        if plane.height(cloud.points[i]) > threshold {
            cloud.points[k] = cloud.points[i];
            cloud.pixels[k] = cloud.pixels[i];
            k += 1;
        }
    }
    cloud.points.truncate(k);
    cloud.pixels.truncate(k);
}
