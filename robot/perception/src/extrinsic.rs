//! [`CameraExtrinsic`]: the eye-to-hand calibration result (camera pose in the robot base frame)
//! as saved by the calibration procedure and loaded by perception, with the camera's serial so a
//! file from another camera is refused.

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::PerceptionError;
use sadp_robot::kinematics::Transform;

/// The camera pose in the robot base frame, from an eye-to-hand calibration.
///
/// On disk (JSON): `{"serial": "...", "base_T_camera": {"rotation": [[..],[..],[..]],
/// "translation": [..]}, "date": "2026-12-13T07:00:00Z", "residual_mm": 0.4, "residual_deg": 0.05}`.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraExtrinsic {
    /// The camera's serial number (RealSense serial, or `sim` for the simulator camera).
    pub serial: String,
    /// `base_T_camera`: maps points in the camera optical frame (z forward, x right, y down,
    /// metres) to the robot base frame.
    pub base_t_camera: Transform,
    /// When the calibration was solved (ISO 8601, UTC).
    pub date: String,
    /// Translation residual of the solve (mm).
    pub residual_mm: f64,
    /// Rotation residual of the solve (degrees).
    pub residual_deg: f64,
}

#[derive(Serialize, Deserialize)]
struct Wire {
    serial: String,
    #[serde(rename = "base_T_camera")]
    base_t_camera: WireTransform,
    date: String,
    residual_mm: f64,
    residual_deg: f64,
}

#[derive(Serialize, Deserialize)]
struct WireTransform {
    rotation: [[f64; 3]; 3],
    translation: [f64; 3],
}

impl CameraExtrinsic {
    /// Checks the values: finite, a proper rotation (orthonormal, det +1 within 1e-6),
    /// non-negative residuals, a non-empty serial. The error names the field.
    pub fn validate(&self) -> Result<(), String> {
        if self.serial.trim().is_empty() {
            return Err("serial is empty".into());
        }
        let r = &self.base_t_camera.rotation;
        if r.iter()
            .flatten()
            .chain(&self.base_t_camera.translation)
            .any(|v| !v.is_finite())
        {
            return Err("base_T_camera has a non-finite entry".into());
        }
        for i in 0..3 {
            for j in 0..3 {
                let d: f64 = (0..3).map(|k| r[k][i] * r[k][j]).sum();
                let want = if i == j { 1.0 } else { 0.0 };
                if (d - want).abs() > 1e-6 {
                    return Err(format!(
                        "base_T_camera rotation is not orthonormal (column {i}·{j} = {d:.6})"
                    ));
                }
            }
        }
        let det = r[0][0] * (r[1][1] * r[2][2] - r[1][2] * r[2][1])
            - r[0][1] * (r[1][0] * r[2][2] - r[1][2] * r[2][0])
            + r[0][2] * (r[1][0] * r[2][1] - r[1][1] * r[2][0]);
        if det < 0.0 {
            return Err(format!(
                "base_T_camera rotation is a reflection (det {det:.3})"
            ));
        }
        for (name, v) in [
            ("residual_mm", self.residual_mm),
            ("residual_deg", self.residual_deg),
        ] {
            if !v.is_finite() || v < 0.0 {
                return Err(format!("{name} = {v} is not a non-negative number"));
            }
        }
        Ok(())
    }

    /// Writes the calibration as pretty JSON (validated first), atomically: a crash or a full
    /// disk leaves the previous calibration in place, never a torn file.
    pub fn save(&self, path: &Path) -> Result<(), PerceptionError> {
        let at = |reason: String| PerceptionError::File {
            path: path.display().to_string(),
            reason,
        };
        self.validate().map_err(at)?;
        let wire = Wire {
            serial: self.serial.clone(),
            base_t_camera: WireTransform {
                rotation: self.base_t_camera.rotation,
                translation: self.base_t_camera.translation,
            },
            date: self.date.clone(),
            residual_mm: self.residual_mm,
            residual_deg: self.residual_deg,
        };
        let text = serde_json::to_string_pretty(&wire).map_err(|e| at(e.to_string()))?;
        sadp_core::durable::write_atomic(path, (text + "\n").as_bytes())
            .map_err(|e| at(e.to_string()))
    }

    /// Reads and validates a calibration file.
    pub fn load(path: &Path) -> Result<Self, PerceptionError> {
        let p = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| PerceptionError::File {
            path: p.clone(),
            reason: e.to_string(),
        })?;
        let w: Wire = serde_json::from_str(&text).map_err(|e| PerceptionError::Format {
            path: p.clone(),
            reason: format!("not a camera calibration: {e}"),
        })?;
        let ext = Self {
            serial: w.serial,
            base_t_camera: Transform {
                rotation: w.base_t_camera.rotation,
                translation: w.base_t_camera.translation,
            },
            date: w.date,
            residual_mm: w.residual_mm,
            residual_deg: w.residual_deg,
        };
        ext.validate()
            .map_err(|reason| PerceptionError::Format { path: p, reason })?;
        Ok(ext)
    }

    /// Reads a calibration file and refuses it unless it was made for `camera_serial`.
    pub fn load_for(path: &Path, camera_serial: &str) -> Result<Self, PerceptionError> {
        let ext = Self::load(path)?;
        ext.check_serial(camera_serial, path)?;
        Ok(ext)
    }

    /// Refuses (one line naming both serials) when this calibration is for another camera.
    pub fn check_serial(&self, camera_serial: &str, path: &Path) -> Result<(), PerceptionError> {
        if self.serial != camera_serial {
            return Err(PerceptionError::SerialMismatch {
                path: path.display().to_string(),
                file_serial: self.serial.clone(),
                camera_serial: camera_serial.to_string(),
            });
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> CameraExtrinsic {
        CameraExtrinsic {
            serial: "123456789012".into(),
            base_t_camera: Transform::from_position_quaternion(
                [1.1, 0.05, 0.6],
                [0.1, 0.8, -0.3, 0.5],
            ),
            date: "2026-12-13T07:00:00Z".into(),
            residual_mm: 0.8,
            residual_deg: 0.07,
        }
    }

    #[test]
    fn round_trips_and_refuses_another_serial() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("cam.json");
        let ext = sample();
        ext.save(&path).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        assert!(text.contains("\"base_T_camera\""), "{text}");
        let back = CameraExtrinsic::load_for(&path, "123456789012").unwrap();
        assert_eq!(back, ext);
        let err = CameraExtrinsic::load_for(&path, "999")
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("123456789012") && err.contains("999") && !err.contains('\n'),
            "{err}"
        );
    }

    #[test]
    fn saving_again_replaces_the_calibration_atomically_and_a_refused_save_keeps_it() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("cam.json");
        let mut ext = sample();
        ext.save(&path).unwrap();
        ext.residual_mm = 0.5;
        ext.save(&path).unwrap();
        assert_eq!(CameraExtrinsic::load(&path).unwrap().residual_mm, 0.5);
        let mut bad = ext.clone();
        bad.residual_deg = -1.0;
        assert!(bad.save(&path).is_err());
        assert_eq!(CameraExtrinsic::load(&path).unwrap(), ext);
        let names: Vec<_> = std::fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names, vec![std::ffi::OsString::from("cam.json")]);
    }

    #[test]
    fn refuses_bad_files_naming_the_field() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("cam.json");
        let mut ext = sample();
        ext.base_t_camera.rotation[0][0] = 2.0;
        let err = ext.save(&path).unwrap_err().to_string();
        assert!(err.contains("orthonormal"), "{err}");
        std::fs::write(&path, "{\"serial\": 3}").unwrap();
        let err = CameraExtrinsic::load(&path).unwrap_err().to_string();
        assert!(
            err.contains("cam.json") && err.contains("not a camera calibration"),
            "{err}"
        );
        let mut ext = sample();
        ext.residual_mm = f64::NAN;
        assert!(ext.validate().unwrap_err().contains("residual_mm"));
        let err = CameraExtrinsic::load(&dir.path().join("missing.json")).unwrap_err();
        assert!(err.to_string().contains("missing.json"), "{err}");
    }
}
