//! Live logging to Rerun (DESIGN.md §4.9): the operator's view of the rollout. Only the app
//! talks to Rerun.
//!
//! Entities (`world` is the robot base frame, Z up): `world/robot/arm` (Capsules3D: the UR5e's
//! links from forward kinematics of the observed joints; `arm/tool` the flange → TCP),
//! `world/robot/fingers` (Capsules3D at the observed opening), `world/robot/tcp` (Transform3D
//! with axes), `world/robot/gripper` (Scalars), `world/robot/trail` (LineStrips3D of the TCP
//! path), `world/objects/<name>` (Boxes3D / Cylinders3D of each scene object, posed each step,
//! where the robot knows its scene: the simulator), `world/target_points` (Points3D),
//! `world/camera` (pose, Pinhole and Image when observations carry an image),
//! `scores/continuation` and `scores/tau` (Scalars), `subgoal` (StateChange phase bands +
//! TextLog), `events` (TextLog), `world/perception/*` (camera image, clusters, selected target;
//! real camera or replay only). Timelines: `step` (sequence) and `sim_time` (seconds of the
//! injected clock). The default blueprint puts the 3D view left, and right the score plot with
//! the phase bands under it on the same time axis, then the log.

mod world;

use std::path::PathBuf;

use anyhow::{Context, Result};
use rerun::blueprint::{
    Blueprint, BlueprintActivation, ContainerLike, Horizontal, Spatial3DView, StateTimelineView,
    TextLogView, TimeSeriesView, Vertical,
};

/// Where the Rerun stream goes (`--rerun spawn | connect[=URL] | save=FILE | off`).
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum RerunSink {
    Off,
    Spawn,
    Connect(String),
    Save(PathBuf),
}

impl RerunSink {
    /// Parses the `--rerun` value: `off`, `spawn`, `connect`, `connect=URL`, `save=FILE`, or a
    /// bare path ending in `.rrd`.
    pub(crate) fn parse(text: &str) -> Result<Self> {
        let t = text.trim();
        Ok(match t {
            "off" | "" => Self::Off,
            "spawn" => Self::Spawn,
            "connect" => Self::Connect("rerun+http://127.0.0.1:9876/proxy".into()),
            _ if t.starts_with("connect=") => Self::Connect(t["connect=".len()..].into()),
            _ if t.starts_with("save=") => Self::Save(t["save=".len()..].into()),
            _ if t.ends_with(".rrd") => Self::Save(t.into()),
            _ => anyhow::bail!(
                "--rerun {t:?}: expected off, spawn, connect, connect=URL, save=FILE or FILE.rrd"
            ),
        })
    }
}

/// A Rerun recording stream, or nothing when the sink is off.
pub(crate) struct RerunLog {
    rec: Option<rerun::RecordingStream>,
    trail: Vec<[f32; 3]>,
}

impl RerunLog {
    /// A logger that logs nothing.
    pub(crate) fn off() -> Self {
        Self {
            rec: None,
            trail: Vec::new(),
        }
    }

    /// Opens the sink and sends the default blueprint.
    pub(crate) fn open(sink: &RerunSink) -> Result<Self> {
        let builder = rerun::RecordingStreamBuilder::new("sadp");
        let rec = match sink {
            RerunSink::Off => return Ok(Self::off()),
            RerunSink::Spawn => builder
                .spawn()
                .context("spawning the Rerun viewer (is `rerun` from rerun-sdk 0.36 on PATH?)")?,
            RerunSink::Connect(url) => builder
                .connect_grpc_opts(url.clone())
                .with_context(|| format!("connecting to the Rerun viewer at {url}"))?,
            RerunSink::Save(path) => {
                // The folder is made as `mkdir -p` would: naming a new folder is not an error.
                if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
                    std::fs::create_dir_all(dir).with_context(|| {
                        format!(
                            "--rerun save={}: cannot create {}",
                            path.display(),
                            dir.display()
                        )
                    })?;
                }
                builder
                    .save(path)
                    .with_context(|| format!("--rerun save={}: cannot write it", path.display()))?
            }
        };
        // The score plot and, under it on the same time axis, the subgoal phase bands.
        let scores: Vec<ContainerLike> = vec![
            TimeSeriesView::new("continuation p_t vs tau")
                .with_origin("scores")
                .into(),
            StateTimelineView::new("subgoal phases")
                .with_origin("subgoal")
                .into(),
        ];
        let side: Vec<ContainerLike> = vec![
            Vertical::new(scores)
                .with_row_shares(vec![3.0_f32, 1.0])
                .into(),
            TextLogView::new("events")
                .with_contents(["events/**", "subgoal/**"])
                .into(),
        ];
        let root: Vec<ContainerLike> = vec![
            Spatial3DView::new("world").with_origin("world").into(),
            Vertical::new(side)
                .with_row_shares(vec![2.0_f32, 1.0])
                .into(),
        ];
        let blueprint =
            Blueprint::new(Horizontal::new(root).with_column_shares(vec![3.0_f32, 2.0]));
        blueprint
            .send(&rec, BlueprintActivation::default())
            .context("sending the default Rerun blueprint")?;
        rec.log_static("world", &rerun::ViewCoordinates::RIGHT_HAND_Z_UP())?;
        rec.log_static("world/robot/tcp", &rerun::TransformAxes3D::new(0.08_f32))?;
        rec.log_static("scores/tau", &rerun::SeriesLines::new().with_names(["tau"]))?;
        rec.log_static(
            "scores/continuation",
            &rerun::SeriesLines::new().with_names(["p_t"]),
        )?;
        Ok(Self {
            rec: Some(rec),
            trail: Vec::new(),
        })
    }

    /// Whether anything is logged (the sink is not off).
    pub(crate) fn is_on(&self) -> bool {
        self.rec.is_some()
    }

    fn at(&self, step: u32, t: f64) -> Option<&rerun::RecordingStream> {
        let rec = self.rec.as_ref()?;
        rec.set_time_sequence("step", i64::from(step));
        rec.set_duration_secs("sim_time", t);
        Some(rec)
    }

    /// Logs the scores of a step: p_t (when the policy gave one) and tau.
    pub(crate) fn log_scores(&self, step: u32, t: f64, p_t: Option<f32>, tau: f32) -> Result<()> {
        let Some(rec) = self.at(step, t) else {
            return Ok(());
        };
        if let Some(p) = p_t {
            rec.log("scores/continuation", &rerun::Scalars::single(f64::from(p)))?;
        }
        rec.log("scores/tau", &rerun::Scalars::single(f64::from(tau)))?;
        Ok(())
    }

    /// Logs the start of a subgoal phase (a StateChange band and a TextLog line).
    pub(crate) fn log_subgoal(&self, step: u32, t: f64, index: usize, text: &str) -> Result<()> {
        let Some(rec) = self.at(step, t) else {
            return Ok(());
        };
        let label = format!("{}. {text}", index + 1);
        rec.log("subgoal", &rerun::StateChange::single(label.clone()))?;
        rec.log("subgoal/log", &rerun::TextLog::new(label))?;
        Ok(())
    }

    /// Ends the phase bands (after the last subgoal or on reset).
    pub(crate) fn log_subgoal_end(&self, step: u32, t: f64, text: &str) -> Result<()> {
        let Some(rec) = self.at(step, t) else {
            return Ok(());
        };
        rec.log("subgoal", &rerun::StateChange::single(text.to_owned()))?;
        Ok(())
    }

    /// Logs who drives from this step on (`policy` / `operator`): a `control` band, the
    /// intervention spans of a takeover.
    pub(crate) fn log_control(&self, step: u32, t: f64, who: &str) -> Result<()> {
        let Some(rec) = self.at(step, t) else {
            return Ok(());
        };
        rec.log("control", &rerun::StateChange::single(who.to_owned()))?;
        Ok(())
    }

    /// Logs an operator or worker event.
    pub(crate) fn log_event(&self, step: u32, t: f64, text: &str) -> Result<()> {
        let Some(rec) = self.at(step, t) else {
            return Ok(());
        };
        rec.log("events", &rerun::TextLog::new(text.to_owned()))?;
        Ok(())
    }

    /// Logs the operator's perception view (real camera or replay): the camera pose, pinhole and
    /// image at `world/perception/camera`, every cluster's pixel box (labelled with its index, and
    /// the object picked for it) at `world/perception/camera/clusters`, the clusters' points
    /// at `world/perception/clusters` (one colour per cluster) and the target points handed to
    /// the policy at `world/perception/target`.
    pub(crate) fn log_perception(
        &self,
        step: u32,
        t: f64,
        view: &sadp_perception::PerceptionView,
    ) -> Result<()> {
        let Some(rec) = self.at(step, t) else {
            return Ok(());
        };
        world::log_camera(
            rec,
            "world/perception/camera",
            &view.base_t_camera,
            &view.intrinsics,
        )?;
        rec.log(
            "world/perception/camera",
            &rerun::Image::from_rgb24(view.rgb.data.clone(), [view.rgb.width, view.rgb.height]),
        )?;
        let picked = |i: usize| -> Vec<&str> {
            let names = view.selected.iter().filter(|(_, c)| **c == i);
            names.map(|(o, _)| o.as_str()).collect()
        };
        let labels: Vec<String> = view
            .clusters
            .iter()
            .map(|c| match picked(c.index).as_slice() {
                [] => format!("#{}", c.index),
                objects => format!("#{} {}", c.index, objects.join(", ")),
            })
            .collect();
        let colour = |i: usize| {
            const PALETTE: [[u8; 3]; 6] = [
                [80, 160, 255],
                [255, 170, 60],
                [120, 220, 120],
                [230, 90, 200],
                [240, 230, 80],
                [90, 220, 220],
            ];
            let [r, g, b] = PALETTE[i % PALETTE.len()];
            rerun::Color::from_rgb(r, g, b)
        };
        rec.log(
            "world/perception/camera/clusters",
            &rerun::Boxes2D::from_mins_and_sizes(
                view.clusters
                    .iter()
                    .map(|c| [c.pixel_box[0] as f32, c.pixel_box[1] as f32]),
                view.clusters.iter().map(|c| {
                    let b = c.pixel_box;
                    [
                        b[2].saturating_sub(b[0]) as f32,
                        b[3].saturating_sub(b[1]) as f32,
                    ]
                }),
            )
            .with_labels(labels)
            .with_colors((0..view.clusters.len()).map(colour)),
        )?;
        let (mut points, mut colours) = (Vec::new(), Vec::new());
        for (i, pts) in view.cluster_points.iter().enumerate() {
            // Every 4th point: enough to see the clusters, a quarter of the bytes.
            points.extend(pts.iter().step_by(4).copied());
            colours.extend(std::iter::repeat_n(colour(i), pts.len().div_ceil(4)));
        }
        rec.log(
            "world/perception/clusters",
            &rerun::Points3D::new(points)
                .with_colors(colours)
                .with_radii([0.002]),
        )?;
        rec.log(
            "world/perception/target",
            &rerun::Points3D::new(view.target_points.iter().copied())
                .with_colors([rerun::Color::from_rgb(255, 60, 60)])
                .with_radii([0.004]),
        )?;
        Ok(())
    }

    /// A new episode starts at `t` (its step 0): clears the trail and the last scene's objects
    /// (another task has other objects).
    pub(crate) fn new_episode(&mut self, t: f64) -> Result<()> {
        self.trail.clear();
        if let Some(rec) = self.at(0, t) {
            rec.log("world/objects", &rerun::Clear::recursive())?;
        }
        Ok(())
    }

    /// Flushes buffered data to the sink (before closing a saved file).
    pub(crate) fn flush(&self) {
        if let Some(rec) = &self.rec {
            let _ = rec.flush_blocking();
        }
    }
}
