//! The OpenCV sidecar (`robot/sidecar/calibrate.py`, embedded in the binary and run with `python
//! -c`): chessboard detection + solvePnP, and the Tsai–Lenz hand-eye solve. One short-lived
//! process per call; JSON header + raw greyscale images on stdin, one JSON line back.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use serde::{Deserialize, Serialize};

use super::{Board, CalibrationError};
use sadp_robot::camera::Intrinsics;
use sadp_robot::kinematics::Transform;

/// The sidecar's source, compiled in so an installed binary needs no source tree.
const SCRIPT: &str = include_str!("../../sidecar/calibrate.py");

pub use crate::python::PYTHON_ENV;

/// A greyscale image, row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct GrayImage {
    pub width: u32,
    pub height: u32,
    pub data: Vec<u8>,
}

/// What the detector found in one image.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum Detection {
    /// The board's pose in the camera optical frame, and the corners' RMS reprojection error.
    Found {
        camera_t_board: Transform,
        reprojection_px: f64,
    },
    /// No usable board, and why.
    Missing { reason: String },
}

/// How to run the sidecar.
#[derive(Debug, Clone, PartialEq)]
pub struct Sidecar {
    python: PathBuf,
}

#[derive(Serialize, Deserialize)]
struct WireTransform {
    rotation: [[f64; 3]; 3],
    translation: [f64; 3],
}

impl From<&Transform> for WireTransform {
    fn from(t: &Transform) -> Self {
        Self {
            rotation: t.rotation,
            translation: t.translation,
        }
    }
}

impl From<WireTransform> for Transform {
    fn from(w: WireTransform) -> Self {
        Transform {
            rotation: w.rotation,
            translation: w.translation,
        }
    }
}

#[derive(Deserialize)]
struct WireDetection {
    found: bool,
    #[serde(rename = "camera_T_board")]
    camera_t_board: Option<WireTransform>,
    reprojection_px: Option<f64>,
    reason: Option<String>,
}

impl Sidecar {
    /// Runs the sidecar with this Python interpreter.
    pub fn new(python: impl Into<PathBuf>) -> Self {
        Self {
            python: python.into(),
        }
    }

    /// The interpreter of [`crate::default_python`]: `$SADP_PYTHON`, else the build tree's
    /// `.venv`, else `python3` (an installed `sadp-tui` uses [`Sidecar::new`] with its own).
    pub fn locate() -> Self {
        Self::new(crate::default_python())
    }

    /// The interpreter this sidecar runs.
    pub fn python(&self) -> &Path {
        &self.python
    }

    /// Detects the board in each image and solves its pose (camera optical frame).
    pub fn detect(
        &self,
        board: &Board,
        intrinsics: &Intrinsics,
        max_reprojection_px: f64,
        images: &[GrayImage],
    ) -> Result<Vec<Detection>, CalibrationError> {
        let (dark, light) = board.orientation_probes();
        let header = serde_json::json!({
            "op": "detect",
            "pattern": [board.cols, board.rows],
            "object_points": board.object_points(),
            "dark_probe": dark,
            "light_probe": light,
            "intrinsics": {"fx": intrinsics.fx, "fy": intrinsics.fy,
                           "cx": intrinsics.cx, "cy": intrinsics.cy},
            "max_reprojection_px": max_reprojection_px,
            "images": images.iter().map(|i| serde_json::json!({"width": i.width, "height": i.height}))
                .collect::<Vec<_>>(),
        });
        let mut body = Vec::new();
        for (n, im) in images.iter().enumerate() {
            if im.data.len() != im.width as usize * im.height as usize {
                return Err(CalibrationError::Camera(format!(
                    "image {n} holds {} bytes, not {} × {}",
                    im.data.len(),
                    im.width,
                    im.height
                )));
            }
            body.extend_from_slice(&im.data);
        }
        let answer = self.call(&header, &body)?;
        let list: Vec<WireDetection> = serde_json::from_value(answer["detections"].clone())
            .map_err(|e| self.protocol(format!("detections: {e}")))?;
        if list.len() != images.len() {
            return Err(self.protocol(format!(
                "{} detections for {} images",
                list.len(),
                images.len()
            )));
        }
        list.into_iter()
            .map(|d| match (d.found, d.camera_t_board, d.reprojection_px) {
                (true, Some(t), Some(px)) if px.is_finite() => Ok(Detection::Found {
                    camera_t_board: t.into(),
                    reprojection_px: px,
                }),
                (true, ..) => Err(self.protocol("a found board without its pose".into())),
                (false, ..) => Ok(Detection::Missing {
                    reason: d.reason.unwrap_or_else(|| "not found".into()),
                }),
            })
            .collect()
    }

    /// Tsai–Lenz eye-to-hand solve: `base_T_camera` from matching robot poses (TCP in the base
    /// frame) and board poses (camera frame).
    pub fn solve_tsai(
        &self,
        base_t_gripper: &[Transform],
        camera_t_board: &[Transform],
    ) -> Result<Transform, CalibrationError> {
        let header = serde_json::json!({
            "op": "solve",
            "base_T_gripper": base_t_gripper.iter().map(WireTransform::from).collect::<Vec<_>>(),
            "camera_T_board": camera_t_board.iter().map(WireTransform::from).collect::<Vec<_>>(),
        });
        let answer = self.call(&header, &[])?;
        let t: WireTransform = serde_json::from_value(answer["base_T_camera"].clone())
            .map_err(|e| self.protocol(format!("base_T_camera: {e}")))?;
        let t = Transform::from(t);
        if t.rotation
            .iter()
            .flatten()
            .chain(&t.translation)
            .any(|v| !v.is_finite())
        {
            return Err(self.protocol("non-finite base_T_camera".into()));
        }
        Ok(t)
    }

    fn protocol(&self, what: String) -> CalibrationError {
        CalibrationError::Sidecar(format!(
            "calibration sidecar ({}) answered badly: {what}",
            self.python.display()
        ))
    }

    /// Runs one request; the answer's `error` (a missing module, an OpenCV failure) becomes a
    /// one-line [`CalibrationError::Sidecar`].
    fn call(
        &self,
        header: &serde_json::Value,
        body: &[u8],
    ) -> Result<serde_json::Value, CalibrationError> {
        let py = self.python.display().to_string();
        let mut child = Command::new(&self.python)
            .arg("-c")
            .arg(SCRIPT)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .map_err(|e| {
                CalibrationError::Sidecar(if e.kind() == std::io::ErrorKind::NotFound {
                    format!(
                        "python interpreter {py} not found (run `make setup` for the .venv, or set {PYTHON_ENV})"
                    )
                } else {
                    format!("cannot start python interpreter {py}: {e}")
                })
            })?;
        if let Some(mut stdin) = child.stdin.take() {
            // A sidecar that fails early (a missing module) closes its stdin: its answer says why.
            let _ = stdin
                .write_all(header.to_string().as_bytes())
                .and_then(|()| stdin.write_all(b"\n"))
                .and_then(|()| stdin.write_all(body));
        }
        let out = child.wait_with_output().map_err(|e| {
            CalibrationError::Sidecar(format!("calibration sidecar ({py}) failed: {e}"))
        })?;
        let stdout = String::from_utf8_lossy(&out.stdout);
        let answer: Option<serde_json::Value> = stdout
            .lines()
            .rev()
            .find_map(|l| serde_json::from_str(l).ok());
        if let Some(msg) = answer.as_ref().and_then(|a| a["error"].as_str()) {
            return Err(CalibrationError::Sidecar(one_line(msg)));
        }
        match answer {
            Some(a) if out.status.success() => Ok(a),
            _ => {
                let stderr = String::from_utf8_lossy(&out.stderr);
                let last = stderr
                    .lines()
                    .rev()
                    .find(|l| !l.trim().is_empty())
                    .unwrap_or("");
                Err(CalibrationError::Sidecar(one_line(&format!(
                    "calibration sidecar ({py}) exited with {}: {last}",
                    out.status
                ))))
            }
        }
    }
}

fn one_line(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}

/// Greyscale (ITU-R BT.601 luma) of an RGB image.
pub fn to_gray(rgb: &sadp_core::RgbImage) -> GrayImage {
    let data = rgb
        .data
        .chunks_exact(3)
        .map(|p| {
            (0.299 * f64::from(p[0]) + 0.587 * f64::from(p[1]) + 0.114 * f64::from(p[2]))
                .round()
                .clamp(0.0, 255.0) as u8
        })
        .collect();
    GrayImage {
        width: rgb.width,
        height: rgb.height,
        data,
    }
}
