//! `--robot ur5e` configured from the environment: `SADP_UR_HOST`, `SADP_UR_PORT_BASE`,
//! `SADP_UR_POINTS`, `SADP_UR_LATE_MS`, `SADP_UR_POWER_ON`, `SADP_UR_MAX_STEP`, `SADP_UR_GRIPPER`
//! (docs/OPERATOR.md),
//! and the target-point source they name.

use std::net::SocketAddr;
use std::time::Duration;

use sadp_perception::PerceptionHandle;
use sadp_ur5e::{GripperConfig, Ur5eConfig, Ur5ePorts, Ur5eRobot};
use sadp_ursim::RemoteScenePoints;

/// A variable of the environment with a value that cannot be used; the message names both.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub(crate) struct ConfigError(String);

impl ConfigError {
    /// An error with this one-line message.
    pub(crate) fn new(message: String) -> Self {
        Self(message)
    }
}

/// Where [`connect_with`] takes target points from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) enum PointsFrom {
    /// No perception configured: observations carry no target points.
    None,
    /// `sadp-ursim`'s embedded scene, over its control channel (port base + 6).
    Ursim,
    /// A camera through perception: `replay:FILE` or `realsense[:SERIAL]` (see
    /// [`super::perception::source_from_env`]).
    Camera(String),
}

/// The config `--robot ur5e` uses, from variables: `SADP_UR_HOST` (default 127.0.0.1),
/// `SADP_UR_PORT_BASE` (default 29999: the controller's real ports), `SADP_UR_POINTS`
/// (`ursim`, `replay:FILE`, `realsense[:SERIAL]` or `none`, default `none`),
/// `SADP_UR_LATE_MS` (milliseconds without an RTDE package before motion is held as "packages
/// late", 10..=10000, default 100), `SADP_UR_POWER_ON` (`1`: power on and release the brakes of
/// a powered-off arm; default `0`: refuse it with one line), `SADP_UR_MAX_STEP` (the largest TCP
/// step of one control step in metres, 0.001..=0.1, default 0.04), `SADP_UR_GRIPPER` (`robotiq`:
/// a Robotiq gripper through its URCap's server, port 63352 / base + 7, reporting the fingers'
/// position — the default, what the shipped bundles need; `digital[:PIN]`: a gripper on standard
/// digital output PIN, 0–7, default 0, reporting only its command). Errors name the variable and
/// value.
pub(crate) fn from_vars(
    var: impl Fn(&str) -> Option<String>,
) -> Result<(Ur5eConfig, u16, PointsFrom), ConfigError> {
    let bad = |k: &str, v: &str, why: &str| ConfigError(format!("{k}={v:?}: {why}"));
    let mut cfg = Ur5eConfig::default();
    if let Some(h) = var("SADP_UR_HOST") {
        cfg.host = h
            .parse()
            .map_err(|_| bad("SADP_UR_HOST", &h, "not an IP address"))?;
    }
    let base = match var("SADP_UR_PORT_BASE") {
        Some(b) => b
            .parse::<u16>()
            .ok()
            .filter(|b| *b > 0 && *b <= u16::MAX - 7)
            .ok_or_else(|| bad("SADP_UR_PORT_BASE", &b, "not a port base (1..65528)"))?,
        None => 29999,
    };
    cfg.ports = Ur5ePorts::from_base(base);
    if let Some(ms) = var("SADP_UR_LATE_MS") {
        let late = ms
            .parse::<u64>()
            .ok()
            .filter(|ms| (10..=10_000).contains(ms))
            .ok_or_else(|| bad("SADP_UR_LATE_MS", &ms, "not a time in ms (10..=10000)"))?;
        cfg.late_after = Duration::from_millis(late);
    }
    cfg.power_on = match var("SADP_UR_POWER_ON").as_deref() {
        None | Some("0") => false,
        Some("1") => true,
        Some(other) => return Err(bad("SADP_UR_POWER_ON", other, "expected 0 or 1")),
    };
    if let Some(m) = var("SADP_UR_MAX_STEP") {
        cfg.max_step = m
            .parse::<f64>()
            .ok()
            .filter(|m| (0.001..=0.1).contains(m))
            .ok_or_else(|| bad("SADP_UR_MAX_STEP", &m, "not a step in metres (0.001..=0.1)"))?;
    }
    cfg.gripper = match var("SADP_UR_GRIPPER").as_deref() {
        None | Some("robotiq") => GripperConfig::Robotiq,
        Some("digital") => GripperConfig::DigitalOutput { pin: 0 },
        Some(other) => match other.strip_prefix("digital:").map(str::parse::<u8>) {
            Some(Ok(pin)) if pin <= 7 => GripperConfig::DigitalOutput { pin },
            _ => {
                let why = "expected robotiq or digital[:PIN] (PIN 0-7)";
                return Err(bad("SADP_UR_GRIPPER", other, why));
            }
        },
    };
    let points = match var("SADP_UR_POINTS").as_deref() {
        None | Some("none") => PointsFrom::None,
        Some("ursim") => PointsFrom::Ursim,
        Some(spec) if super::perception::is_camera_spec(spec) => {
            PointsFrom::Camera(spec.to_owned())
        }
        Some(other) => {
            let why = "expected ursim, replay:FILE, realsense[:SERIAL] or none";
            return Err(bad("SADP_UR_POINTS", other, why));
        }
    };
    Ok((cfg, base, points))
}

/// The safety limits the workstation wraps the UR5e in ([`sadp_robot::Limited`]): the driver's
/// own workspace box and largest step, one definition for both (the driver keeps clamping with
/// them too, as the last line before the controller).
pub(crate) fn limits(cfg: &sadp_ur5e::Ur5eConfig) -> sadp_robot::Limits {
    sadp_robot::Limits::with_max_step(cfg.workspace.min, cfg.workspace.max, cfg.max_step)
}

/// Connects as `--robot ur5e` does, configured by the variables `var` reads (the environment;
/// see [`from_vars`]); with a camera, also returns the handle of its perception pipeline.
pub(crate) fn connect_with(
    var: impl Fn(&str) -> Option<String> + Copy,
) -> anyhow::Result<(Ur5eRobot, Option<PerceptionHandle>)> {
    let (cfg, base, points) = from_vars(var)?;
    let control = SocketAddr::new(cfg.host, base.saturating_add(6));
    let timeout = cfg.connect_timeout;
    // A camera opens before the arm connects: no camera or a wrong calibration stops here.
    let camera = match &points {
        PointsFrom::Camera(spec) => Some(super::perception::source_from_env(spec, var)?),
        _ => None,
    };
    let robot = Ur5eRobot::connect(cfg)?;
    Ok(match (points, camera) {
        (_, Some(c)) => {
            let handle = c.handle();
            (robot.with_target_points(Box::new(c)), Some(handle))
        }
        (PointsFrom::Ursim, None) => (
            robot.with_target_points(Box::new(RemoteScenePoints::new(control, timeout))),
            None,
        ),
        (_, None) => (robot, None),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn config_from_variables_names_bad_values() {
        let vars = |pairs: &'static [(&'static str, &'static str)]| {
            move |k: &str| {
                pairs
                    .iter()
                    .find(|(n, _)| *n == k)
                    .map(|(_, v)| v.to_string())
            }
        };
        let (cfg, base, points) = from_vars(vars(&[])).unwrap();
        assert_eq!((base, points), (29999, PointsFrom::None));
        assert_eq!(
            cfg.ports,
            Ur5ePorts {
                dashboard: 29999,
                script: 30003,
                rtde: 30004,
                gripper: 63352,
            }
        );
        assert_eq!(cfg.gripper, GripperConfig::Robotiq);
        let (cfg, _, _) = from_vars(vars(&[("SADP_UR_GRIPPER", "digital:3")])).unwrap();
        assert_eq!(cfg.gripper, GripperConfig::DigitalOutput { pin: 3 });
        let err = from_vars(vars(&[("SADP_UR_GRIPPER", "digital:9")])).unwrap_err();
        assert!(
            err.to_string().starts_with("SADP_UR_GRIPPER=\"digital:9\""),
            "{err}"
        );
        let (cfg, _, points) = from_vars(vars(&[
            ("SADP_UR_PORT_BASE", "40000"),
            ("SADP_UR_POINTS", "ursim"),
        ]))
        .unwrap();
        assert_eq!(cfg.ports.rtde, 40005);
        assert_eq!(points, PointsFrom::Ursim);
        let err = from_vars(vars(&[("SADP_UR_HOST", "robot!")])).unwrap_err();
        assert!(err.to_string().contains("SADP_UR_HOST=\"robot!\""), "{err}");
        let err = from_vars(vars(&[("SADP_UR_PORT_BASE", "0")])).unwrap_err();
        assert!(err.to_string().contains("SADP_UR_PORT_BASE"), "{err}");
        let (cfg, _, _) = from_vars(vars(&[])).unwrap();
        assert_eq!(cfg.late_after, Duration::from_millis(100));
        let (cfg, _, _) = from_vars(vars(&[("SADP_UR_LATE_MS", "1000")])).unwrap();
        assert_eq!(cfg.late_after, Duration::from_secs(1));
        for bad in [
            &[("SADP_UR_LATE_MS", "0")],
            &[("SADP_UR_LATE_MS", "fast")],
            &[("SADP_UR_LATE_MS", "20000")],
        ] {
            let err = from_vars(vars(bad)).unwrap_err();
            assert!(err.to_string().contains("SADP_UR_LATE_MS"), "{err}");
        }
        // Power-on is the operator's choice, never a side effect of connecting.
        let (cfg, _, _) = from_vars(vars(&[])).unwrap();
        assert!(!cfg.power_on);
        let (cfg, _, _) = from_vars(vars(&[("SADP_UR_POWER_ON", "1")])).unwrap();
        assert!(cfg.power_on);
        let err = from_vars(vars(&[("SADP_UR_POWER_ON", "yes")])).unwrap_err();
        assert!(
            err.to_string().contains("SADP_UR_POWER_ON=\"yes\""),
            "{err}"
        );
        let (cfg, _, _) = from_vars(vars(&[])).unwrap();
        assert_eq!(cfg.max_step, 0.04);
        let (cfg, _, _) = from_vars(vars(&[("SADP_UR_MAX_STEP", "0.02")])).unwrap();
        assert_eq!(cfg.max_step, 0.02);
        let err = from_vars(vars(&[("SADP_UR_MAX_STEP", "0.5")])).unwrap_err();
        assert!(err.to_string().contains("SADP_UR_MAX_STEP"), "{err}");
    }

    #[test]
    fn ur5e_points_variable_names_camera_sources() {
        let points = |v: &'static str| {
            from_vars(move |k| (k == "SADP_UR_POINTS").then(|| v.to_string())).map(|r| r.2)
        };
        assert_eq!(
            points("replay:/data/seq.mcap").unwrap(),
            PointsFrom::Camera("replay:/data/seq.mcap".into())
        );
        assert_eq!(
            points("realsense").unwrap(),
            PointsFrom::Camera("realsense".into())
        );
        assert_eq!(
            points("realsense:843112071234").unwrap(),
            PointsFrom::Camera("realsense:843112071234".into())
        );
        let err = points("camera").unwrap_err().to_string();
        assert!(
            err.contains("SADP_UR_POINTS=\"camera\"") && err.contains("replay:FILE"),
            "{err}"
        );
    }
}
