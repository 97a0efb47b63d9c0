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

/// Allocation-free variant for the control loop: `out` receives the samples, `min_dist` is
/// reusable scratch space (both keep their capacity between calls).
pub fn farthest_point_sample_into(
    points: &[[f32; 3]],
    n: usize,
    out: &mut Vec<[f32; 3]>,
    min_dist: &mut Vec<f32>,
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
    min_dist.clear();
    min_dist.resize(points.len(), f32::INFINITY);
    let mut current = 0usize;
    for _ in 0..n {
        let c = points[current];
        out.push(c);
        let mut best = 0usize;
        let mut best_d = -1.0f32;
        for (i, (p, d)) in points.iter().zip(min_dist.iter_mut()).enumerate() {
            let dx = p[0] - c[0];
            let dy = p[1] - c[1];
            let dz = p[2] - c[2];
            let dist = dx * dx + dy * dy + dz * dz;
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
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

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
