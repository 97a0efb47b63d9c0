//! Per-dimension min–max normalisation to [-1, 1] (DP3), as `policy.json` `normaliser` gives it.

use serde::Deserialize;

/// Min and max of one quantity (points xyz, proprio, action), per dimension.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct MinMax {
    pub min: Vec<f32>,
    pub max: Vec<f32>,
}

/// Ranges below this are treated as constant dimensions (scale 1, like the trainer's clamp).
const MIN_RANGE: f32 = 1e-6;

impl MinMax {
    /// Number of dimensions.
    pub fn dim(&self) -> usize {
        self.min.len()
    }

    /// `x -> 2 (x - min) / (max - min) - 1` per dimension, in place; `x.len()` must be a multiple
    /// of [`MinMax::dim`] (rows of dimension `dim`).
    pub fn normalise(&self, x: &mut [f32]) {
        let d = self.dim().max(1);
        for row in x.chunks_mut(d) {
            for ((v, &lo), &hi) in row.iter_mut().zip(&self.min).zip(&self.max) {
                let range = (hi - lo).max(MIN_RANGE);
                *v = 2.0 * (*v - lo) / range - 1.0;
            }
        }
    }

    /// The inverse of [`MinMax::normalise`], in place.
    pub fn denormalise(&self, x: &mut [f32]) {
        let d = self.dim().max(1);
        for row in x.chunks_mut(d) {
            for ((v, &lo), &hi) in row.iter_mut().zip(&self.min).zip(&self.max) {
                let range = (hi - lo).max(MIN_RANGE);
                *v = (*v + 1.0) * 0.5 * range + lo;
            }
        }
    }

    /// Checks lengths and finiteness; the message names the problem.
    pub(crate) fn check(&self, dim: usize) -> Result<(), String> {
        if self.min.len() != dim || self.max.len() != dim {
            return Err(format!(
                "expected {dim} values in min and max, got {} and {}",
                self.min.len(),
                self.max.len()
            ));
        }
        if let Some(i) = (0..dim).find(|&i| {
            !self.min[i].is_finite() || !self.max[i].is_finite() || self.max[i] < self.min[i]
        }) {
            return Err(format!(
                "dimension {i}: min {} max {} (must be finite, max >= min)",
                self.min[i], self.max[i]
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trips_and_maps_range_to_unit_interval() {
        let n = MinMax {
            min: vec![0.0, -2.0],
            max: vec![1.0, 2.0],
        };
        let mut x = vec![0.0, -2.0, 1.0, 2.0, 0.5, 0.0];
        n.normalise(&mut x);
        assert_eq!(x, vec![-1.0, -1.0, 1.0, 1.0, 0.0, 0.0]);
        n.denormalise(&mut x);
        assert_eq!(x, vec![0.0, -2.0, 1.0, 2.0, 0.5, 0.0]);
    }

    #[test]
    fn constant_dimension_does_not_divide_by_zero() {
        let n = MinMax {
            min: vec![3.0],
            max: vec![3.0],
        };
        let mut x = vec![3.0];
        n.normalise(&mut x);
        assert!(x[0].is_finite());
        assert!(n.check(2).is_err());
        assert!(n.check(1).is_ok());
    }
}
