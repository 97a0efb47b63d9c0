//! The primitive shapes of the simulator's objects: boxes and z-axis cylinders, with analytic ray
//! intersection (for the camera) and seeded surface sampling (for target point clouds).

use rand::Rng;
use rand_chacha::ChaCha8Rng;

use crate::kinematics::Transform;

/// A primitive shape in its part's local frame (centred at the origin).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Shape {
    /// A box with these half extents (x, y, z).
    Cuboid { half: [f64; 3] },
    /// A cylinder along local z.
    Cylinder { radius: f64, half_height: f64 },
}

impl Shape {
    /// Half extents of the shape's local bounding box.
    pub fn half_extents(&self) -> [f64; 3] {
        match *self {
            Shape::Cuboid { half } => half,
            Shape::Cylinder {
                radius,
                half_height,
            } => [radius, radius, half_height],
        }
    }

    fn surface_areas(&self) -> [f64; 3] {
        match *self {
            Shape::Cuboid { half: [x, y, z] } => [8.0 * y * z, 8.0 * x * z, 8.0 * x * y],
            Shape::Cylinder {
                radius,
                half_height,
            } => [
                2.0 * std::f64::consts::PI * radius * 2.0 * half_height,
                std::f64::consts::PI * radius * radius * 2.0,
                0.0,
            ],
        }
    }

    /// Total surface area (m²).
    pub fn area(&self) -> f64 {
        self.surface_areas().iter().sum()
    }

    /// A point sampled uniformly on the surface, in the local frame.
    pub fn sample_surface(&self, rng: &mut ChaCha8Rng) -> [f64; 3] {
        let areas = self.surface_areas();
        let total = areas.iter().sum::<f64>().max(1e-12);
        let pick = rng.random::<f64>() * total;
        let sign = if rng.random::<bool>() { 1.0 } else { -1.0 };
        let u = rng.random::<f64>() * 2.0 - 1.0;
        let v = rng.random::<f64>() * 2.0 - 1.0;
        match *self {
            Shape::Cuboid { half: [x, y, z] } => {
                if pick < areas[0] {
                    [sign * x, u * y, v * z]
                } else if pick < areas[0] + areas[1] {
                    [u * x, sign * y, v * z]
                } else {
                    [u * x, v * y, sign * z]
                }
            }
            Shape::Cylinder {
                radius,
                half_height,
            } => {
                let a = rng.random::<f64>() * std::f64::consts::TAU;
                if pick < areas[0] {
                    [radius * a.cos(), radius * a.sin(), u * half_height]
                } else {
                    let r = radius * rng.random::<f64>().sqrt();
                    [r * a.cos(), r * a.sin(), sign * half_height]
                }
            }
        }
    }

    /// Distance along a local-frame ray (origin `o`, direction `d`) to the first hit in
    /// `(0, t_max)`, with the local outward normal.
    pub fn ray_hit(&self, o: [f64; 3], d: [f64; 3], t_max: f64) -> Option<(f64, [f64; 3])> {
        match *self {
            Shape::Cuboid { half } => ray_box(o, d, half, t_max),
            Shape::Cylinder {
                radius,
                half_height,
            } => ray_cylinder(o, d, radius, half_height, t_max),
        }
    }
}

fn ray_box(o: [f64; 3], d: [f64; 3], h: [f64; 3], t_max: f64) -> Option<(f64, [f64; 3])> {
    let mut t0 = 0.0_f64;
    let mut t1 = t_max;
    let mut axis = 0;
    let mut sign = 1.0;
    for i in 0..3 {
        if d[i].abs() < 1e-12 {
            if o[i].abs() > h[i] {
                return None;
            }
            continue;
        }
        let inv = 1.0 / d[i];
        let (mut ta, mut tb) = ((-h[i] - o[i]) * inv, (h[i] - o[i]) * inv);
        let mut s = -1.0;
        if ta > tb {
            std::mem::swap(&mut ta, &mut tb);
            s = 1.0;
        }
        if ta > t0 {
            t0 = ta;
            axis = i;
            sign = s;
        }
        t1 = t1.min(tb);
        if t0 > t1 {
            return None;
        }
    }
    if t0 <= 0.0 {
        return None;
    }
    let mut n = [0.0; 3];
    n[axis] = sign;
    Some((t0, n))
}

fn ray_cylinder(o: [f64; 3], d: [f64; 3], r: f64, hh: f64, t_max: f64) -> Option<(f64, [f64; 3])> {
    let mut best: Option<(f64, [f64; 3])> = None;
    let a = d[0] * d[0] + d[1] * d[1];
    if a > 1e-12 {
        let b = 2.0 * (o[0] * d[0] + o[1] * d[1]);
        let c = o[0] * o[0] + o[1] * o[1] - r * r;
        let disc = b * b - 4.0 * a * c;
        if disc >= 0.0 {
            let t = (-b - disc.sqrt()) / (2.0 * a);
            let z = o[2] + t * d[2];
            if t > 0.0 && t < t_max && z.abs() <= hh {
                let p = [o[0] + t * d[0], o[1] + t * d[1]];
                best = Some((t, [p[0] / r, p[1] / r, 0.0]));
            }
        }
    }
    if d[2].abs() > 1e-12 {
        for s in [1.0, -1.0] {
            let t = (s * hh - o[2]) / d[2];
            if t > 0.0 && t < best.map_or(t_max, |b| b.0) {
                let x = o[0] + t * d[0];
                let y = o[1] + t * d[1];
                if x * x + y * y <= r * r {
                    best = Some((t, [0.0, 0.0, s]));
                }
            }
        }
    }
    best
}

/// World-frame axis-aligned bounding box of a shape at `pose`: (min, max).
pub fn world_aabb(shape: &Shape, pose: &Transform) -> ([f64; 3], [f64; 3]) {
    let h = shape.half_extents();
    let c = pose.translation;
    let mut ext = [0.0; 3];
    for (i, e) in ext.iter_mut().enumerate() {
        *e = (0..3).map(|j| pose.rotation[i][j].abs() * h[j]).sum();
    }
    (
        [c[0] - ext[0], c[1] - ext[1], c[2] - ext[2]],
        [c[0] + ext[0], c[1] + ext[1], c[2] + ext[2]],
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn samples_lie_on_the_surface_and_rays_hit_the_near_face() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let b = Shape::Cuboid {
            half: [0.1, 0.2, 0.3],
        };
        for _ in 0..100 {
            let p = b.sample_surface(&mut rng);
            let on_face = (0..3).any(|i| (p[i].abs() - b.half_extents()[i]).abs() < 1e-12);
            assert!(on_face, "{p:?}");
        }
        let (t, n) = b.ray_hit([0.0, 0.0, 1.0], [0.0, 0.0, -1.0], 10.0).unwrap();
        assert!((t - 0.7).abs() < 1e-12 && n == [0.0, 0.0, 1.0]);
        let c = Shape::Cylinder {
            radius: 0.1,
            half_height: 0.05,
        };
        let (t, _) = c.ray_hit([1.0, 0.0, 0.0], [-1.0, 0.0, 0.0], 10.0).unwrap();
        assert!((t - 0.9).abs() < 1e-12);
        assert!(c.ray_hit([1.0, 0.5, 0.0], [-1.0, 0.0, 0.0], 10.0).is_none());
    }
}
