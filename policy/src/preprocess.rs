//! Observation pre-processing: N_obs history with edge padding, farthest point sampling to the
//! bundle's point count (with a cache: the older observation of a step is the newer one of the
//! previous step), min–max normalisation into the graph's input buffers.

use sadp_core::{Observation, Proprio, farthest_point_sample_into};

use crate::{MinMax, PolicyError};

/// One cached FPS result.
#[derive(Debug, Default, Clone)]
struct FpsEntry {
    valid: bool,
    t: f64,
    input: Vec<[f32; 3]>,
    output: Vec<[f32; 3]>,
}

/// Reusable buffers and the FPS cache.
#[derive(Debug, Clone)]
pub(crate) struct Preprocessor {
    n_obs: usize,
    n_points: usize,
    cache: [FpsEntry; 2],
    next_slot: usize,
    scratch: Vec<f32>,
    sampled: Vec<[f32; 3]>,
}

/// The observation slot `i` of `n_obs` from `history` (oldest first), edge-padded with the oldest.
pub(crate) fn history_slot(history: &[Observation], n_obs: usize, i: usize) -> &Observation {
    let missing = n_obs.saturating_sub(history.len());
    let start = history.len().saturating_sub(n_obs);
    &history[start + i.saturating_sub(missing)]
}

/// Writes the proprio vector (DESIGN §4.1 order) into `out` (20 values) without allocating.
/// The TCP quaternion is put in the tool-down hemisphere first (what the trainer saw), whatever
/// sign the robot reported.
pub(crate) fn write_proprio(p: &Proprio, out: &mut [f32]) {
    let mut tcp = p.tcp.to_array();
    let q = sadp_core::rotation::canonical_quaternion([tcp[3], tcp[4], tcp[5], tcp[6]]);
    tcp[3..].copy_from_slice(&q);
    let values = p
        .joint_positions
        .iter()
        .chain(&p.joint_velocities)
        .chain(&tcp)
        .chain(std::iter::once(&p.gripper));
    for (o, &v) in out.iter_mut().zip(values) {
        *o = v as f32;
    }
}

impl Preprocessor {
    pub(crate) fn new(n_obs: usize, n_points: usize) -> Self {
        Self {
            n_obs,
            n_points,
            cache: [FpsEntry::default(), FpsEntry::default()],
            next_slot: 0,
            scratch: Vec::new(),
            sampled: Vec::with_capacity(n_points),
        }
    }

    /// Forgets the cached clouds.
    pub(crate) fn reset(&mut self) {
        for e in &mut self.cache {
            e.valid = false;
        }
    }

    /// Fills `points` [n_obs, n_points, 3] and `proprio` [n_obs, P], both normalised.
    pub(crate) fn fill(
        &mut self,
        history: &[Observation],
        points_norm: &MinMax,
        proprio_norm: &MinMax,
        points: &mut [f32],
        proprio: &mut [f32],
    ) -> Result<(), PolicyError> {
        if history.is_empty() {
            return Err(PolicyError::Input(
                "the observation history is empty".into(),
            ));
        }
        let pdim = proprio_norm.dim();
        let stride = self.n_points * 3;
        for i in 0..self.n_obs {
            let obs = history_slot(history, self.n_obs, i);
            if obs
                .target_points
                .iter()
                .any(|p| p.iter().any(|v| !v.is_finite()))
            {
                return Err(PolicyError::Input(format!(
                    "target_points of the observation at t = {} hold a non-finite value",
                    obs.t
                )));
            }
            let dst = &mut points[i * stride..(i + 1) * stride];
            self.sample_into(obs, dst)?;
            points_norm.normalise(dst);
            let pdst = &mut proprio[i * pdim..(i + 1) * pdim];
            write_proprio(&obs.proprio, pdst);
            if pdst.iter().any(|v| !v.is_finite()) {
                return Err(PolicyError::Input(format!(
                    "proprio of the observation at t = {} holds a non-finite value",
                    obs.t
                )));
            }
            proprio_norm.normalise(pdst);
        }
        Ok(())
    }

    fn sample_into(&mut self, obs: &Observation, dst: &mut [f32]) -> Result<(), PolicyError> {
        let hit = self.cache.iter().position(|e| {
            e.valid && e.t.to_bits() == obs.t.to_bits() && e.input == obs.target_points
        });
        let slot = match hit {
            Some(s) => s,
            None => {
                farthest_point_sample_into(
                    &obs.target_points,
                    self.n_points,
                    &mut self.sampled,
                    &mut self.scratch,
                )
                .map_err(|e| PolicyError::Input(e.to_string()))?;
                let s = self.next_slot;
                self.next_slot = (s + 1) % self.cache.len();
                let e = &mut self.cache[s];
                e.valid = true;
                e.t = obs.t;
                e.input.clear();
                e.input.extend_from_slice(&obs.target_points);
                std::mem::swap(&mut e.output, &mut self.sampled);
                s
            }
        };
        for (d, p) in dst.chunks_exact_mut(3).zip(&self.cache[slot].output) {
            d.copy_from_slice(p);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use sadp_core::Pose;

    fn obs(t: f64, x: f32) -> Observation {
        Observation {
            t,
            proprio: Proprio {
                joint_positions: [t; 6],
                joint_velocities: [0.0; 6],
                tcp: Pose::IDENTITY,
                gripper: 1.0,
            },
            target_points: vec![[x, 0.0, 0.0], [x + 1.0, 0.0, 0.0]],
            rgb: None,
            depth: None,
        }
    }

    #[test]
    fn history_is_edge_padded_with_the_oldest() {
        let h = [obs(0.0, 0.0)];
        assert_eq!(history_slot(&h, 2, 0).t, 0.0);
        assert_eq!(history_slot(&h, 2, 1).t, 0.0);
        let h = [obs(0.0, 0.0), obs(1.0, 0.0), obs(2.0, 0.0)];
        assert_eq!(history_slot(&h, 2, 0).t, 1.0);
        assert_eq!(history_slot(&h, 2, 1).t, 2.0);
    }

    #[test]
    fn fills_normalised_buffers_and_rejects_empty_clouds() {
        let unit = |d: usize| MinMax {
            min: vec![-1.0; d],
            max: vec![1.0; d],
        };
        let mut pre = Preprocessor::new(2, 4);
        let mut pts = vec![0f32; 2 * 4 * 3];
        let mut pro = vec![0f32; 40];
        let h = [obs(0.0, 0.0), obs(1.0, 0.5)];
        pre.fill(&h, &unit(3), &unit(20), &mut pts, &mut pro)
            .unwrap();
        assert_eq!(&pts[..6], &[0.0, 0.0, 0.0, 1.0, 0.0, 0.0]);
        assert_eq!(&pts[12..15], &[0.5, 0.0, 0.0]);
        assert_eq!(pro[20], 1.0, "joint 0 of the newer observation");
        // Cached: the same clouds again give the same buffers.
        let before = pts.clone();
        pre.fill(&h, &unit(3), &unit(20), &mut pts, &mut pro)
            .unwrap();
        assert_eq!(pts, before);
        let mut empty = obs(2.0, 0.0);
        empty.target_points.clear();
        let err = pre
            .fill(&[empty], &unit(3), &unit(20), &mut pts, &mut pro)
            .unwrap_err()
            .to_string();
        assert!(err.contains("empty"), "{err}");
    }
}
