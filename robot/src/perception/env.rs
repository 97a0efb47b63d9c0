//! Perception configured from the environment, for `--robot ur5e` (`SADP_UR_POINTS`):
//! `replay:FILE` (a recorded sequence, looped, one frame per observation) or `realsense[:SERIAL]`
//! (the D435 through the sidecar). `SADP_CAMERA_CALIBRATION=FILE` gives the eye-to-hand
//! calibration (required for a RealSense; for a replay it replaces the recorded camera pose),
//! `SADP_PERCEPTION_MAX_AGE` the stale-frame limit in seconds (default 0.5) and
//! `SADP_UR_PICK=object=index,…` picks clusters of the first frame without the TUI (headless runs)
//! and `SADP_SEGMENTER_URL=http://…` lets a segmentation service pick the others (default off).

use std::path::Path;
use std::sync::{Arc, Mutex};

use sadp_core::{Clock, SystemClock};

use super::PerceptionError;
use super::extrinsic::CameraExtrinsic;
use super::realsense::{RealSenseCamera, RealSenseConfig};
use super::replay::{Playback, ReplayCamera};
use super::segmenter::HttpSegmenter;
use super::target::{CameraPose, CameraTargetPoints, PerceptionConfig, PerceptionHandle};
use crate::camera::Camera;

static ACTIVE: Mutex<Option<PerceptionHandle>> = Mutex::new(None);

/// The handle of the camera source [`source_from_env`] made last in this process (the TUI lists
/// clusters, takes the operator's pick and logs the operator view through it).
pub fn active_handle() -> Option<PerceptionHandle> {
    ACTIVE.lock().unwrap_or_else(|e| e.into_inner()).clone()
}

fn bad(var: &str, value: &str, why: impl std::fmt::Display) -> PerceptionError {
    PerceptionError::NoCamera(format!("{var}={value:?}: {why}"))
}

/// Whether `spec` names a camera source (`replay:FILE`, `realsense`, `realsense:SERIAL`).
pub fn is_camera_spec(spec: &str) -> bool {
    spec.starts_with("replay:") || spec == "realsense" || spec.starts_with("realsense:")
}

/// Opens the camera source `spec` names, configured by `var` (see the module doc).
pub fn source_from_env(
    spec: &str,
    var: impl Fn(&str) -> Option<String>,
) -> Result<CameraTargetPoints, PerceptionError> {
    let clock: Arc<dyn Clock> = Arc::new(SystemClock::new());
    let mut config = PerceptionConfig::default();
    if let Some(v) = var("SADP_PERCEPTION_MAX_AGE") {
        config.max_age = v
            .parse::<f64>()
            .ok()
            .filter(|a| a.is_finite() && *a > 0.0)
            .ok_or_else(|| {
                bad(
                    "SADP_PERCEPTION_MAX_AGE",
                    &v,
                    "not a positive number of seconds",
                )
            })?;
    }
    let calibration = match var("SADP_CAMERA_CALIBRATION") {
        Some(p) => Some(CameraExtrinsic::load(Path::new(&p))?),
        None => None,
    };
    let (camera, pose): (Box<dyn Camera>, CameraPose) =
        if let Some(file) = spec.strip_prefix("replay:") {
            let cam = ReplayCamera::open(
                Path::new(file),
                Playback::PerCapture { looped: true },
                clock.clone(),
            )?;
            let pose = calibration.map_or(CameraPose::FromFrames, CameraPose::Calibrated);
            (Box::new(cam), pose)
        } else if spec == "realsense" || spec.starts_with("realsense:") {
            let Some(ext) = calibration else {
                return Err(bad(
                    "SADP_UR_POINTS",
                    spec,
                    "a RealSense needs SADP_CAMERA_CALIBRATION=FILE (the eye-to-hand calibration)",
                ));
            };
            let serial = spec.strip_prefix("realsense:").map(str::to_owned);
            let cam = RealSenseCamera::open(
                RealSenseConfig {
                    serial,
                    ..RealSenseConfig::default()
                },
                clock.clone(),
            )?;
            (Box::new(cam), CameraPose::Calibrated(ext))
        } else {
            return Err(bad(
                "SADP_UR_POINTS",
                spec,
                "expected replay:FILE or realsense[:SERIAL]",
            ));
        };
    let mut source = CameraTargetPoints::new(camera, pose, clock, config)?;
    if let Some(url) = var("SADP_SEGMENTER_URL") {
        let seg = HttpSegmenter::new(&url, std::time::Duration::from_secs(5))?;
        source = source.with_segmenter(Box::new(seg));
    }
    let handle = source.handle();
    if let Some(picks) = var("SADP_UR_PICK") {
        for item in picks.split(',').filter(|s| !s.trim().is_empty()) {
            let (object, index) = item
                .split_once('=')
                .and_then(|(o, i)| Some((o.trim(), i.trim().parse::<usize>().ok()?)))
                .ok_or_else(|| {
                    bad(
                        "SADP_UR_PICK",
                        &picks,
                        format!("{item:?} is not object=index"),
                    )
                })?;
            handle.pick(object, index)?;
        }
    }
    *ACTIVE.lock().unwrap_or_else(|e| e.into_inner()) = Some(handle);
    Ok(source)
}
