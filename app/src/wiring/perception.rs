//! Perception configured from the environment, for `--robot ur5e` (`SADP_UR_POINTS`):
//! `replay:FILE` (a recorded sequence, looped, one frame per observation) or `realsense[:SERIAL]`
//! (the D435 through the sidecar). `SADP_CAMERA_CALIBRATION=FILE` gives the eye-to-hand
//! calibration (required for a RealSense; for a replay it replaces the recorded camera pose),
//! `SADP_PERCEPTION_MAX_AGE` the stale-frame limit in seconds (default 0.5) and
//! `SADP_UR_PICK=object=index,…` picks clusters of the first frame without the TUI (headless runs)
//! and `SADP_SEGMENTER_URL=http[s]://…` lets a segmentation service pick the others (default off).

use std::path::Path;
use std::sync::Arc;

use sadp_core::{Clock, SystemClock};
use sadp_perception::{
    CameraExtrinsic, CameraPose, CameraTargetPoints, HttpSegmenter, PerceptionConfig,
    PerceptionError, Playback, RealSenseCamera, RealSenseConfig, ReplayCamera,
};
use sadp_robot::camera::Camera;

fn bad(var: &str, value: &str, why: impl std::fmt::Display) -> PerceptionError {
    PerceptionError::NoCamera(format!("{var}={value:?}: {why}"))
}

/// Whether `spec` names a camera source (`replay:FILE`, `realsense`, `realsense:SERIAL`).
pub(crate) fn is_camera_spec(spec: &str) -> bool {
    spec.starts_with("replay:") || spec == "realsense" || spec.starts_with("realsense:")
}

/// Opens the camera source `spec` names, configured by `var` (see the module doc).
pub(crate) fn source_from_env(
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
                    python: crate::assets::current().python(),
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
    Ok(source)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use sadp_core::TaskId;
    use sadp_perception::record_sequence;
    use sadp_robot::{Robot, SceneSpec, TargetPointSource};
    use sadp_sim::{SimConfig, SimRobot};

    #[test]
    fn source_from_env_replays_a_file_with_headless_picks() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("seq.mcap");
        let mut sim = SimRobot::new(SimConfig {
            image_size: (320, 240),
            ..SimConfig::default()
        });
        let scene = SceneSpec {
            task: TaskId::PutRubbishInBin,
            seed: 0,
        };
        sim.reset(scene).unwrap();
        record_sequence(&path, "sim", &mut sim, 2).unwrap();
        let spec = format!("replay:{}", path.display());
        let vars = |pick: &'static str| {
            move |k: &str| match k {
                "SADP_UR_PICK" => Some(pick.to_string()),
                "SADP_PERCEPTION_MAX_AGE" => Some("0.25".to_string()),
                _ => None,
            }
        };
        let mut source = source_from_env(&spec, vars("rubbish=0, bin=1")).unwrap();
        let handle = source.handle();
        assert_eq!(handle.picked(), ["bin", "rubbish"]);
        let names = ["rubbish".to_string(), "bin".to_string()];
        let pts = source.target_points(&names).unwrap();
        let view = handle.view().unwrap();
        assert_eq!((view.selected["rubbish"], view.selected["bin"]), (0, 1));
        let picked: Vec<[f32; 3]> = [0, 1]
            .iter()
            .flat_map(|&i| view.cluster_points[i].clone())
            .collect();
        assert!(pts.len() == 512 && pts.iter().all(|p| picked.contains(p)));
        // Looped replay: more observations than recorded frames keep working.
        for _ in 0..3 {
            assert!(source.target_points(&names).is_ok());
        }
        let err = source_from_env(&spec, vars("rubbish=9"))
            .unwrap_err()
            .to_string();
        assert!(err.contains("no cluster #9 for \"rubbish\""), "{err}");
        let err = source_from_env("replay:/nonexistent/seq.mcap", vars(""))
            .unwrap_err()
            .to_string();
        assert!(err.contains("/nonexistent/seq.mcap"), "{err}");
        let err = source_from_env("realsense", |_| None)
            .unwrap_err()
            .to_string();
        assert!(err.contains("SADP_CAMERA_CALIBRATION"), "{err}");
    }
}
