//! Choosing the target clusters: the operator picks one cluster per object the plan names (once
//! per rollout), or a [`TargetSegmenter`] picks it; the pick is then tracked from frame to frame
//! by nearest centroid.

use std::collections::BTreeMap;

use super::PerceptionError;
use super::cluster::Cluster;
use sadp_robot::camera::CameraFrame;

/// A cluster as listed to the operator.
#[derive(Debug, Clone, PartialEq)]
pub struct ClusterSummary {
    /// Index in this frame's listing (most points first).
    pub index: usize,
    /// Centroid in the base frame (m).
    pub centroid: [f32; 3],
    /// Extent along base x, y, z (m).
    pub size: [f32; 3],
    pub points: usize,
    /// Pixel bounding box in the colour image: `[u0, v0, u1, v1]` (exclusive upper bounds).
    pub pixel_box: [u32; 4],
}

impl std::fmt::Display for ClusterSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let c = self.centroid;
        let s = self.size.map(|v| v * 100.0);
        write!(
            f,
            "#{} at ({:.3}, {:.3}, {:.3}) m, {:.0}×{:.0}×{:.0} cm, {} points",
            self.index, c[0], c[1], c[2], s[0], s[1], s[2], self.points
        )
    }
}

/// Picks the cluster showing a named object (an open-vocabulary segmentation service, …).
pub trait TargetSegmenter: Send {
    /// The index into `clusters` of the cluster showing `object` in `frame`, or `None`.
    fn pick(
        &mut self,
        object: &str,
        frame: &CameraFrame,
        clusters: &[ClusterSummary],
    ) -> Result<Option<usize>, PerceptionError>;
}

/// The picked objects and where each was last seen.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TargetTracker {
    tracks: BTreeMap<String, [f32; 3]>,
    /// Largest centroid move between consecutive frames (m) still taken as the same object.
    pub max_jump: f32,
}

fn dist(a: [f32; 3], b: [f32; 3]) -> f32 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

impl TargetTracker {
    /// An empty tracker.
    pub fn new(max_jump: f32) -> Self {
        Self {
            tracks: BTreeMap::new(),
            max_jump,
        }
    }

    /// Starts tracking `object` at `centroid`.
    pub fn pick(&mut self, object: &str, centroid: [f32; 3]) {
        self.tracks.insert(object.to_owned(), centroid);
    }

    /// Forgets every pick (a new rollout).
    pub fn clear(&mut self) {
        self.tracks.clear();
    }

    /// Whether `object` has been picked.
    pub fn has(&self, object: &str) -> bool {
        self.tracks.contains_key(object)
    }

    /// The picked objects.
    pub fn objects(&self) -> impl Iterator<Item = &str> {
        self.tracks.keys().map(String::as_str)
    }

    /// Where `object` is among clusters with these `centroids`: the nearest to its last position,
    /// within `max_jump`; the track is left as it is. The error says how far the nearest one was.
    pub fn locate(&self, object: &str, centroids: &[[f32; 3]]) -> Result<usize, PerceptionError> {
        let Some(last) = self.tracks.get(object).copied() else {
            return Err(PerceptionError::Selection(format!(
                "no cluster picked for {object:?}"
            )));
        };
        let best = centroids
            .iter()
            .enumerate()
            .map(|(i, c)| (i, dist(*c, last)))
            .min_by(|a, b| a.1.total_cmp(&b.1));
        match best {
            Some((i, d)) if d <= self.max_jump => Ok(i),
            Some((_, d)) => Err(PerceptionError::Selection(format!(
                "lost {object:?}: the nearest cluster is {:.0} mm from where it was (limit {:.0} mm); pick it again",
                d * 1000.0,
                self.max_jump * 1000.0
            ))),
            None => Err(PerceptionError::Selection(format!(
                "lost {object:?}: no clusters in the workspace"
            ))),
        }
    }

    /// Finds `object` among `clusters` ([`TargetTracker::locate`]) and moves its track there.
    pub fn follow(&mut self, object: &str, clusters: &[Cluster]) -> Result<usize, PerceptionError> {
        let centroids: Vec<[f32; 3]> = clusters.iter().map(|c| c.centroid).collect();
        let i = self.locate(object, &centroids)?;
        self.tracks.insert(object.to_owned(), clusters[i].centroid);
        Ok(i)
    }
}
