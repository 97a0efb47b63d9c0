//! Farthest point sampling (DP3 / SADP pre-processing): one implementation, used by the training
//! set export and by the policy runtime so both see the same 512 points.

use crate::CoreError;

/// Samples `n` points by farthest point sampling, starting deterministically from the first
/// point. A cloud with fewer than `n` points is returned whole and then repeated in order until it
/// has `n` points. An empty cloud is an error (the policy must never run on no points).
pub fn farthest_point_sample(points: &[[f32; 3]], n: usize) -> Result<Vec<[f32; 3]>, CoreError> {
    let mut out = Vec::with_capacity(n);
    let mut scratch = Vec::new();
    farthest_point_sample_into(points, n, &mut out, &mut scratch)?;
    Ok(out)
}

/// Allocation-free variant for the control loop: `out` receives the samples, `scratch` is
/// reusable working space (both keep their capacity between calls).
///
/// The points are copied once into a structure-of-arrays layout so that the distance update and
/// the arg-max, the two passes per sample, compile to SIMD loops. Ties go to the lowest index, so
/// the result is the same as the textbook loop (pinned by a test against it).
pub fn farthest_point_sample_into(
    points: &[[f32; 3]],
    n: usize,
    out: &mut Vec<[f32; 3]>,
    scratch: &mut Vec<f32>,
) -> Result<(), CoreError> {
    out.clear();
    if points.is_empty() {
        return Err(CoreError::InvalidField {
            field: "target_points".into(),
            value: "0 points".into(),
            reason: "the point cloud is empty: the target objects are not visible".into(),
        });
    }
    if n == 0 {
        return Ok(());
    }
    if points.len() <= n {
        out.extend((0..n).map(|i| points[i % points.len()]));
        return Ok(());
    }
    let len = points.len();
    scratch.clear();
    scratch.resize(4 * len, f32::INFINITY);
    let (xs, rest) = scratch.split_at_mut(len);
    let (ys, rest) = rest.split_at_mut(len);
    let (zs, min_dist) = rest.split_at_mut(len);
    for (i, p) in points.iter().enumerate() {
        xs[i] = p[0];
        ys[i] = p[1];
        zs[i] = p[2];
    }
    let mut current = 0usize;
    for _ in 0..n {
        let c = points[current];
        out.push(c);
        for i in 0..len {
            let dx = xs[i] - c[0];
            let dy = ys[i] - c[1];
            let dz = zs[i] - c[2];
            let dist = dx * dx + dy * dy + dz * dz;
            min_dist[i] = if dist < min_dist[i] {
                dist
            } else {
                min_dist[i]
            };
        }
        current = first_argmax(min_dist);
    }
    Ok(())
}

/// Index of the first maximum: a lane-wise maximum (vectorisable), then a scan for its first
/// occurrence.
fn first_argmax(values: &[f32]) -> usize {
    const LANES: usize = 8;
    let mut lanes = [f32::NEG_INFINITY; LANES];
    let chunks = values.chunks_exact(LANES);
    let tail = chunks.remainder();
    for chunk in chunks {
        for j in 0..LANES {
            lanes[j] = if chunk[j] > lanes[j] {
                chunk[j]
            } else {
                lanes[j]
            };
        }
    }
    let mut max = f32::NEG_INFINITY;
    for &v in lanes.iter().chain(tail) {
        if v > max {
            max = v;
        }
    }
    values.iter().position(|&v| v == max).unwrap_or(0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::Strategy;

    #[test]
    fn picks_spread_points_deterministically() {
        let pts = [
            [0.0, 0.0, 0.0],
            [0.01, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.5, 0.0, 0.0],
        ];
        let s = farthest_point_sample(&pts, 3).unwrap();
        assert_eq!(s, vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.5, 0.0, 0.0]]);
        assert_eq!(farthest_point_sample(&pts, 3).unwrap(), s);
    }

    /// The textbook loop the optimised version must agree with, point for point.
    fn reference_fps(points: &[[f32; 3]], n: usize) -> Vec<[f32; 3]> {
        let mut min_dist = vec![f32::INFINITY; points.len()];
        let mut out = Vec::new();
        let mut current = 0;
        for _ in 0..n {
            let c = points[current];
            out.push(c);
            let (mut best, mut best_d) = (0, -1.0f32);
            for (i, (p, d)) in points.iter().zip(min_dist.iter_mut()).enumerate() {
                let dist = (p[0] - c[0]) * (p[0] - c[0])
                    + (p[1] - c[1]) * (p[1] - c[1])
                    + (p[2] - c[2]) * (p[2] - c[2]);
                if dist < *d {
                    *d = dist;
                }
                if *d > best_d {
                    best_d = *d;
                    best = i;
                }
            }
            current = best;
        }
        out
    }

    proptest::proptest! {
        #[test]
        fn matches_the_reference_loop(
            pts in proptest::collection::vec(
                // Coarse coordinates make exact distance ties common.
                (0i8..6, 0i8..6, 0i8..3).prop_map(|(x, y, z)| [x as f32 * 0.01, y as f32 * 0.01, z as f32 * 0.01]),
                1..300),
            n in 1usize..80,
        ) {
            if pts.len() > n {
                proptest::prop_assert_eq!(farthest_point_sample(&pts, n).unwrap(), reference_fps(&pts, n));
            }
        }
    }

    #[test]
    fn repeats_small_clouds_and_rejects_empty() {
        let pts = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]];
        let s = farthest_point_sample(&pts, 5).unwrap();
        assert_eq!(s.len(), 5);
        assert_eq!(s[4], pts[0]);
        let err = farthest_point_sample(&[], 512).unwrap_err().to_string();
        assert!(err.contains("empty"), "{err}");
    }
}
