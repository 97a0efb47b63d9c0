//! [`CameraTargetPoints`]: camera frames → the target objects' points in the robot base frame,
//! the [`TargetPointSource`] the UR5e backend's observations take their points from. A stale or
//! missing frame, an unpicked target or a lost one (that no segmenter names again) is an error (the rollout pauses with its message),
//! never old points.

use std::collections::BTreeMap;
use std::sync::{Arc, Mutex, MutexGuard};

use sadp_core::{Clock, RgbImage, farthest_point_sample_into};

use super::PerceptionError;
use super::cloud::{PixelCloud, WorkspaceBox, depth_to_base_points};
use super::cluster::{Cluster, ClusterParams, cluster_cloud};
use super::extrinsic::CameraExtrinsic;
use super::plane::{Plane, PlaneFit, fit_table_plane, remove_plane};
use super::select::{ClusterSummary, TargetSegmenter, TargetTracker};
use sadp_robot::RobotError;
use sadp_robot::TargetPointSource;
use sadp_robot::camera::{Camera, CameraFrame, Intrinsics};
use sadp_robot::kinematics::Transform;

/// Tunables of the target-point pipeline.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PerceptionConfig {
    pub workspace: WorkspaceBox,
    /// Depths beyond this (m) are ignored.
    pub max_depth: f32,
    pub plane: PlaneFit,
    pub clusters: ClusterParams,
    /// A frame older than this (s) is stale.
    pub max_age: f64,
    /// Tracking limit: largest centroid move between frames (m).
    pub max_jump: f32,
    /// Points returned per observation (farthest point sampling; 0 = all).
    pub sample: usize,
}

impl Default for PerceptionConfig {
    fn default() -> Self {
        Self {
            workspace: WorkspaceBox::PAPER,
            max_depth: 2.5,
            plane: PlaneFit::default(),
            clusters: ClusterParams::default(),
            max_age: 0.5,
            max_jump: 0.08,
            sample: 512,
        }
    }
}

/// Where the camera pose comes from.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum CameraPose {
    /// The pose each frame carries (the simulator's camera, a recorded sequence).
    FromFrames,
    /// An eye-to-hand calibration (checked against the camera's serial).
    Calibrated(CameraExtrinsic),
}

/// The result of processing one frame.
#[derive(Debug, Clone, Default)]
pub struct Segmentation {
    /// Points left after cropping and table removal, with their pixels.
    pub cloud: PixelCloud,
    pub plane: Option<Plane>,
    pub clusters: Vec<Cluster>,
}

impl Segmentation {
    /// The clusters as listed to the operator (`width` = image width for pixel boxes).
    pub fn summaries(&self, width: u32) -> Vec<ClusterSummary> {
        let w = width.max(1);
        self.clusters
            .iter()
            .enumerate()
            .map(|(index, c)| {
                let mut b = [u32::MAX, u32::MAX, 0, 0];
                for &m in &c.members {
                    let px = self.cloud.pixels[m as usize];
                    let (u, v) = (px % w, px / w);
                    b = [b[0].min(u), b[1].min(v), b[2].max(u + 1), b[3].max(v + 1)];
                }
                ClusterSummary {
                    index,
                    centroid: c.centroid,
                    size: c.size(),
                    points: c.members.len(),
                    pixel_box: b,
                }
            })
            .collect()
    }

    /// The points of cluster `i`.
    pub fn cluster_points(&self, i: usize) -> Vec<[f32; 3]> {
        self.clusters.get(i).map_or_else(Vec::new, |c| {
            c.members
                .iter()
                .map(|&m| self.cloud.points[m as usize])
                .collect()
        })
    }
}

/// Crops, removes the table and clusters one frame seen from `base_t_camera`.
pub fn segment_frame(
    frame: &CameraFrame,
    base_t_camera: &Transform,
    config: &PerceptionConfig,
) -> Segmentation {
    let mut cloud = PixelCloud::default();
    depth_to_base_points(
        frame,
        base_t_camera,
        &config.workspace,
        config.max_depth,
        &mut cloud,
    );
    let plane = fit_table_plane(&cloud.points, &config.plane, 0x5AD9);
    if let Some(p) = &plane {
        remove_plane(&mut cloud, p, config.plane.removal_band(p));
    }
    let clusters = cluster_cloud(&cloud, &config.clusters);
    Segmentation {
        cloud,
        plane,
        clusters,
    }
}

/// What the operator sees of the latest frame (for the Rerun view).
#[derive(Debug, Clone)]
pub struct PerceptionView {
    pub t: f64,
    pub rgb: RgbImage,
    pub intrinsics: Intrinsics,
    pub base_t_camera: Transform,
    pub clusters: Vec<ClusterSummary>,
    /// Points of each cluster (same order as `clusters`).
    pub cluster_points: Vec<Vec<[f32; 3]>>,
    /// Picked object → its cluster index in this frame.
    pub selected: BTreeMap<String, usize>,
    /// Picked object → the pixels of its cluster (row-major indices into the image).
    pub selected_pixels: BTreeMap<String, Vec<u32>>,
    /// The points last returned to the robot (after sampling).
    pub target_points: Vec<[f32; 3]>,
}

/// The latest frame's clusters and where each picked object is among them: what the operator
/// picks from (the TUI's perception pane).
#[derive(Debug, Clone, PartialEq)]
pub struct PerceptionListing {
    /// The camera's serial, if it reports one.
    pub serial: Option<String>,
    /// Capture time of the frame (s) and its image size (pixels).
    pub t: f64,
    pub image_size: (u32, u32),
    /// The clusters, most points first (`ClusterSummary::index` is what a pick names).
    pub clusters: Vec<ClusterSummary>,
    /// Each picked object and its cluster in this listing (`None`: none within the tracking
    /// limit of where it was last seen: lost).
    pub picks: BTreeMap<String, Option<usize>>,
}

struct Inner {
    camera: Box<dyn Camera>,
    pose: CameraPose,
    clock: Arc<dyn Clock>,
    config: PerceptionConfig,
    tracker: TargetTracker,
    segmenter: Option<Box<dyn TargetSegmenter>>,
    latest: Option<(CameraFrame, Segmentation)>,
    view: Option<PerceptionView>,
    scratch: Vec<f32>,
    /// Forget every pick when the scene is reset ([`CameraTargetPoints::forget_picks_on_reset`]).
    forget_on_reset: bool,
}

/// Target points from a camera: the [`TargetPointSource`] for the real robot, for replays and
/// for the simulator's camera.
pub struct CameraTargetPoints {
    inner: Arc<Mutex<Inner>>,
    points_source: String,
}

/// A second handle on a [`CameraTargetPoints`] (the TUI lists clusters and takes the operator's
/// pick through it while the robot owns the source).
#[derive(Clone)]
pub struct PerceptionHandle {
    inner: Arc<Mutex<Inner>>,
}

impl std::fmt::Debug for CameraTargetPoints {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CameraTargetPoints").finish_non_exhaustive()
    }
}

impl std::fmt::Debug for PerceptionHandle {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PerceptionHandle").finish_non_exhaustive()
    }
}

fn lock(m: &Mutex<Inner>) -> MutexGuard<'_, Inner> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

impl CameraTargetPoints {
    /// Target points from `camera` placed by `pose`; a calibration for another serial (or for
    /// a camera that reports none) is refused here, in one line naming both.
    pub fn new(
        camera: Box<dyn Camera>,
        pose: CameraPose,
        clock: Arc<dyn Clock>,
        config: PerceptionConfig,
    ) -> Result<Self, PerceptionError> {
        if let CameraPose::Calibrated(ext) = &pose {
            let serial = camera.serial().unwrap_or_else(|| "(none reported)".into());
            ext.check_serial(&serial, std::path::Path::new("the calibration"))?;
        }
        Ok(Self {
            inner: Arc::new(Mutex::new(Inner {
                camera,
                pose,
                clock,
                tracker: TargetTracker::new(config.max_jump),
                config,
                segmenter: None,
                latest: None,
                view: None,
                scratch: Vec::new(),
                forget_on_reset: false,
            })),
            points_source: "camera".into(),
        })
    }

    /// What episodes record as the points' source ([`TargetPointSource::points_source`];
    /// `camera` unless set: the simulator's ideal camera says `camera:ideal`).
    pub fn with_points_source(mut self, source: &str) -> Self {
        self.points_source = source.to_owned();
        self
    }

    /// Forgets every pick when the robot resets its scene (the simulator re-arranges its world
    /// at every reset, so the segmenter picks again on the next frame). A real table is not
    /// re-arranged by a reset: without this, picks are kept (the operator clears them).
    pub fn forget_picks_on_reset(self) -> Self {
        lock(&self.inner).forget_on_reset = true;
        self
    }

    /// Lets `segmenter` pick objects the operator has not picked.
    pub fn with_segmenter(self, segmenter: Box<dyn TargetSegmenter>) -> Self {
        lock(&self.inner).segmenter = Some(segmenter);
        self
    }

    /// A handle for listing clusters and picking targets while the robot owns this source.
    pub fn handle(&self) -> PerceptionHandle {
        PerceptionHandle {
            inner: self.inner.clone(),
        }
    }
}

impl Inner {
    /// Captures a frame, refuses it when stale, segments it.
    fn refresh(&mut self) -> Result<(), PerceptionError> {
        self.latest = None;
        let frame = self.camera.capture().map_err(|e| match e {
            RobotError::Perception(m) => PerceptionError::NoCamera(m),
            other => PerceptionError::NoCamera(other.to_string()),
        })?;
        let now = self.clock.now();
        let age = now - frame.t;
        if !age.is_finite() || age > self.config.max_age {
            return Err(PerceptionError::Stale(format!(
                "the newest frame is {age:.2} s old (limit {:.2} s): camera dropped frames or stopped",
                self.config.max_age
            )));
        }
        let pose = match &self.pose {
            CameraPose::FromFrames => frame.extrinsics,
            CameraPose::Calibrated(e) => e.base_t_camera,
        };
        let seg = segment_frame(&frame, &pose, &self.config);
        self.latest = Some((frame, seg));
        Ok(())
    }

    fn summaries(&self) -> Vec<ClusterSummary> {
        self.latest
            .as_ref()
            .map_or_else(Vec::new, |(f, s)| s.summaries(f.intrinsics.width))
    }

    fn current_listing(&self) -> Option<PerceptionListing> {
        let (frame, seg) = self.latest.as_ref()?;
        let centroids: Vec<[f32; 3]> = seg.clusters.iter().map(|c| c.centroid).collect();
        let picks = self
            .tracker
            .objects()
            .map(|o| (o.to_owned(), self.tracker.locate(o, &centroids).ok()))
            .collect();
        Some(PerceptionListing {
            serial: self.camera.serial(),
            t: frame.t,
            image_size: (frame.intrinsics.width, frame.intrinsics.height),
            clusters: seg.summaries(frame.intrinsics.width),
            picks,
        })
    }

    fn listing(&self) -> String {
        let s = self.summaries();
        if s.is_empty() {
            return "no clusters in the workspace".into();
        }
        s.iter()
            .map(ToString::to_string)
            .collect::<Vec<_>>()
            .join("; ")
    }

    /// Asks the segmenter (if any) which cluster of the latest frame shows `object` and picks
    /// it; whether it named one.
    fn ask_segmenter(&mut self, object: &str) -> Result<bool, PerceptionError> {
        let (Some(seg), Some((frame, s))) = (self.segmenter.as_mut(), &self.latest) else {
            return Ok(false);
        };
        let list = s.summaries(frame.intrinsics.width);
        if let Some(i) = seg.pick(object, frame, &list)?
            && let Some(c) = list.get(i)
        {
            self.tracker.pick(object, c.centroid);
            return Ok(true);
        }
        Ok(false)
    }

    /// `object`'s cluster in the latest frame, its track moved there.
    fn follow(&mut self, object: &str) -> Result<usize, PerceptionError> {
        let Some((_, seg)) = &self.latest else {
            return Err(PerceptionError::Stale("no frame".into()));
        };
        self.tracker.follow(object, &seg.clusters)
    }

    fn points_for(&mut self, objects: &[String]) -> Result<Vec<[f32; 3]>, PerceptionError> {
        if let Err(e) = self.refresh() {
            self.view = None;
            return Err(e);
        }
        let mut selected = BTreeMap::new();
        let mut points = Vec::new();
        for obj in objects {
            if !self.tracker.has(obj) {
                self.ask_segmenter(obj)?;
            }
            if !self.tracker.has(obj) {
                return Err(PerceptionError::Selection(format!(
                    "pick the cluster showing {obj:?}: {}",
                    self.listing()
                )));
            }
            let i = match self.follow(obj) {
                Ok(i) => i,
                // Lost (it moved farther than the tracking limit, or merged with what touches
                // it): a segmenter, when there is one, names its cluster again.
                Err(lost) if self.segmenter.is_some() => {
                    if !self.ask_segmenter(obj)? {
                        return Err(lost);
                    }
                    self.follow(obj)?
                }
                Err(e) => return Err(e),
            };
            let Some((_, seg)) = &self.latest else {
                return Err(PerceptionError::Stale("no frame".into()));
            };
            // Objects that touch share a cluster: take its points once.
            if !selected.values().any(|&j| j == i) {
                points.extend(seg.cluster_points(i));
            }
            selected.insert(obj.clone(), i);
        }
        let mut out = Vec::new();
        if self.config.sample > 0 && !points.is_empty() {
            farthest_point_sample_into(&points, self.config.sample, &mut out, &mut self.scratch)
                .map_err(|e| PerceptionError::Selection(e.to_string()))?;
        } else {
            out = points;
        }
        self.view = self.latest.as_ref().map(|(f, s)| PerceptionView {
            t: f.t,
            rgb: f.rgb.clone(),
            intrinsics: f.intrinsics,
            base_t_camera: match &self.pose {
                CameraPose::FromFrames => f.extrinsics,
                CameraPose::Calibrated(e) => e.base_t_camera,
            },
            clusters: s.summaries(f.intrinsics.width),
            cluster_points: (0..s.clusters.len()).map(|i| s.cluster_points(i)).collect(),
            selected_pixels: selected
                .iter()
                .map(|(o, &i)| {
                    let px = s.clusters[i]
                        .members
                        .iter()
                        .map(|&m| s.cloud.pixels[m as usize]);
                    (o.clone(), px.collect())
                })
                .collect(),
            selected,
            target_points: out.clone(),
        });
        Ok(out)
    }
}

impl TargetPointSource for CameraTargetPoints {
    fn target_points(&mut self, objects: &[String]) -> Result<Vec<[f32; 3]>, RobotError> {
        Ok(lock(&self.inner).points_for(objects)?)
    }

    fn points_source(&self) -> &str {
        &self.points_source
    }

    /// A camera re-arranges nothing (`Ok(None)`); with [`CameraTargetPoints::forget_picks_on_reset`]
    /// the picks and the last frame are forgotten.
    fn reset_scene(
        &mut self,
        _scene: sadp_robot::SceneSpec,
    ) -> Result<Option<[f64; 6]>, RobotError> {
        let mut g = lock(&self.inner);
        if g.forget_on_reset {
            g.tracker.clear();
            g.latest = None;
            g.view = None;
        }
        Ok(None)
    }
}

impl PerceptionHandle {
    /// Captures a fresh frame and lists its clusters (most points first).
    pub fn clusters(&self) -> Result<Vec<ClusterSummary>, PerceptionError> {
        let mut g = lock(&self.inner);
        g.refresh()?;
        Ok(g.summaries())
    }

    /// Captures a fresh frame and lists its clusters with the picked objects among them.
    pub fn list(&self) -> Result<PerceptionListing, PerceptionError> {
        let mut g = lock(&self.inner);
        g.refresh()?;
        g.current_listing()
            .ok_or_else(|| PerceptionError::Stale("no frame".into()))
    }

    /// The listing of the latest frame (the last observation's, or the last [`Self::list`]'s)
    /// without capturing; `None` before the first frame or after a failed capture.
    pub fn listing(&self) -> Option<PerceptionListing> {
        lock(&self.inner).current_listing()
    }

    /// Picks cluster `index` of the latest listing (capturing one if there is none) as
    /// `object`, to be tracked from now on.
    pub fn pick(&self, object: &str, index: usize) -> Result<ClusterSummary, PerceptionError> {
        let mut g = lock(&self.inner);
        if g.latest.is_none() {
            g.refresh()?;
        }
        let list = g.summaries();
        let Some(c) = list.get(index).cloned() else {
            return Err(PerceptionError::Selection(format!(
                "no cluster #{index} for {object:?} ({} listed: {})",
                list.len(),
                g.listing()
            )));
        };
        g.tracker.pick(object, c.centroid);
        Ok(c)
    }

    /// Forgets every pick (call at the start of a rollout).
    pub fn clear_picks(&self) {
        lock(&self.inner).tracker.clear();
    }

    /// The objects picked so far.
    pub fn picked(&self) -> Vec<String> {
        lock(&self.inner)
            .tracker
            .objects()
            .map(str::to_owned)
            .collect()
    }

    /// The latest successful observation as the operator sees it; `None` after an error.
    pub fn view(&self) -> Option<PerceptionView> {
        lock(&self.inner).view.clone()
    }
}
