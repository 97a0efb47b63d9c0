//! [`ObjectIdSegmenter`]: a **stand-in for a segmentation service**, for the simulator's camera
//! only. Where a real cell asks an open-vocabulary service (`SADP_SEGMENTER_URL`,
//! [`super::HttpSegmenter`]) which cluster shows "bin", this reads the simulator's per-pixel
//! object ids (`CameraFrame::object_ids`), which no real camera has, and answers from the same
//! inputs the service gets — the frame and the clusters' pixel boxes: the object's mask is the
//! pixels of its id that have a depth, and the cluster whose box holds most of the mask (recall ×
//! precision of the mask in the box) shows it. A perfect segmenter, then: what it leaves to the
//! pipeline (noise, occlusion, clustering, tracking) is what a real one would.

use std::sync::Arc;

use super::PerceptionError;
use super::extrinsic::CameraExtrinsic;
use super::select::{ClusterSummary, TargetSegmenter};
use super::target::{CameraPose, CameraTargetPoints, PerceptionConfig};
use sadp_core::Clock;
use sadp_robot::camera::{Camera, CameraFrame};
use sadp_robot::kinematics::Transform;

/// The target-point pipeline on a simulated camera whose pose is known (the simulator's cell
/// camera): placed by that pose as a calibration file tied to the camera's serial would place it,
/// picks by the stand-in [`ObjectIdSegmenter`] over `lookup`, forgotten at each scene reset. The
/// one construction `SADP_SIM_POINTS=camera` (sadp-tui) and the perception bench use.
pub fn simulated_camera_points(
    camera: Box<dyn Camera>,
    base_t_camera: Transform,
    clock: Arc<dyn Clock>,
    lookup: ObjectIdLookup,
) -> Result<CameraTargetPoints, PerceptionError> {
    let calibration = CameraExtrinsic {
        serial: camera.serial().unwrap_or_default(),
        base_t_camera,
        date: "2026-12-22T00:00:00Z".to_owned(),
        residual_mm: 0.0,
        residual_deg: 0.0,
    };
    Ok(CameraTargetPoints::new(
        camera,
        CameraPose::Calibrated(calibration),
        clock,
        PerceptionConfig::default(),
    )?
    .with_segmenter(Box::new(ObjectIdSegmenter::new(lookup)))
    .forget_picks_on_reset())
}

/// Names a scene object's id in the frames' `object_ids` (`None`: not an object of the scene).
pub type ObjectIdLookup = Box<dyn Fn(&str) -> Option<u16> + Send>;

/// The stand-in segmenter (see the module doc).
pub struct ObjectIdSegmenter {
    lookup: ObjectIdLookup,
}

impl std::fmt::Debug for ObjectIdSegmenter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ObjectIdSegmenter").finish_non_exhaustive()
    }
}

/// Less of the object's mask than this inside a cluster's box: that cluster does not show it.
const MIN_RECALL: f64 = 0.5;

impl ObjectIdSegmenter {
    /// A segmenter reading the ids `lookup` names.
    pub fn new(lookup: ObjectIdLookup) -> Self {
        Self { lookup }
    }
}

impl TargetSegmenter for ObjectIdSegmenter {
    fn pick(
        &mut self,
        object: &str,
        frame: &CameraFrame,
        clusters: &[ClusterSummary],
    ) -> Result<Option<usize>, PerceptionError> {
        let id = (self.lookup)(object).ok_or_else(|| {
            PerceptionError::Selection(format!(
                "the simulated scene has no object {object:?} to segment"
            ))
        })?;
        let w = frame.intrinsics.width.max(1);
        let mask: Vec<(u32, u32)> = frame
            .object_ids
            .iter()
            .zip(&frame.depth.data)
            .enumerate()
            .filter(|(_, (o, z))| **o == id && **z > 0.0)
            .map(|(i, _)| (i as u32 % w, i as u32 / w))
            .collect();
        if mask.is_empty() {
            return Ok(None);
        }
        let best = clusters
            .iter()
            .map(|c| {
                let [u0, v0, u1, v1] = c.pixel_box;
                let inside = mask
                    .iter()
                    .filter(|(u, v)| *u >= u0 && *u < u1 && *v >= v0 && *v < v1)
                    .count() as f64;
                let area =
                    (f64::from(u1.saturating_sub(u0)) * f64::from(v1.saturating_sub(v0))).max(1.0);
                let recall = inside / mask.len() as f64;
                (c.index, recall, recall * inside / area)
            })
            .filter(|(_, recall, _)| *recall >= MIN_RECALL)
            .max_by(|a, b| a.2.total_cmp(&b.2));
        Ok(best.map(|(i, _, _)| i))
    }
}
