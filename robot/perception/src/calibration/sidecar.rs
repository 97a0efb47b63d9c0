//! The OpenCV sidecar (`robot/sidecar/calibrate.py`, embedded in the binary and run with `python
//! -c`): chessboard detection + solvePnP, and the Tsai–Lenz hand-eye solve. One short-lived
//! process per call; JSON header + raw greyscale images on stdin, one JSON line back. Stdin is
//! written on its own thread while stdout and stderr are read (no pipe deadlock, whatever the
//! sizes), each output is capped, and a call that outlives its timeout kills the process.

use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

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

/// How long one sidecar call may take by default (a detection over 20 full-HD images takes a
/// few seconds; OpenCV's import about one).
pub const SIDECAR_TIMEOUT: Duration = Duration::from_secs(120);
/// The most bytes kept of the sidecar's stdout (its answer is one JSON line); more is read and
/// dropped.
const MAX_STDOUT_BYTES: usize = 16 << 20;
/// The most bytes kept of its stderr (the last ones, for the error message).
const MAX_STDERR_BYTES: usize = 64 << 10;

/// How to run the sidecar.
#[derive(Debug, Clone, PartialEq)]
pub struct Sidecar {
    python: PathBuf,
    timeout: Duration,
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
            timeout: SIDECAR_TIMEOUT,
        }
    }

    /// The same sidecar with another time limit per call.
    pub fn with_timeout(self, timeout: Duration) -> Self {
        Self { timeout, ..self }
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
        let mut input = header.to_string().into_bytes();
        input.push(b'\n');
        input.extend_from_slice(body);
        let out = run_to_end(&mut child, input, self.timeout)
            .map_err(|e| CalibrationError::Sidecar(format!("calibration sidecar ({py}) {e}")))?;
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

/// What a finished sidecar left.
struct Output {
    status: std::process::ExitStatus,
    stdout: Vec<u8>,
    stderr: Vec<u8>,
}

/// Feeds `input` to the child's stdin on one thread while two others drain stdout and stderr,
/// and waits at most `timeout` for it to exit (then kills it).
fn run_to_end(child: &mut Child, input: Vec<u8>, timeout: Duration) -> Result<Output, String> {
    // A sidecar that fails early (a missing module) closes its stdin: its answer says why, so
    // a failed write is not an error here.
    let writer = child.stdin.take().map(|mut stdin| {
        std::thread::spawn(move || {
            let _ = stdin.write_all(&input);
        })
    });
    let stdout = child
        .stdout
        .take()
        .map(|r| drain(r, MAX_STDOUT_BYTES, false));
    let stderr = child
        .stderr
        .take()
        .map(|r| drain(r, MAX_STDERR_BYTES, true));
    let deadline = Instant::now() + timeout;
    let status = loop {
        match child.try_wait() {
            Ok(Some(status)) => break status,
            Ok(None) if Instant::now() >= deadline => {
                let _ = child.kill();
                let _ = child.wait();
                return Err(format!(
                    "did not answer within {:.1} s and was killed",
                    timeout.as_secs_f64()
                ));
            }
            Ok(None) => std::thread::sleep(Duration::from_millis(5)),
            Err(e) => return Err(format!("failed: {e}")),
        }
    };
    let join = |h: Option<JoinHandle<Vec<u8>>>| h.and_then(|h| h.join().ok()).unwrap_or_default();
    if let Some(w) = writer {
        let _ = w.join();
    }
    Ok(Output {
        status,
        stdout: join(stdout),
        stderr: join(stderr),
    })
}

/// Reads `r` to its end on a thread, keeping the first (or, with `tail`, the last) `keep`
/// bytes; the rest is read and dropped, so the child never blocks on a full pipe.
fn drain(mut r: impl Read + Send + 'static, keep: usize, tail: bool) -> JoinHandle<Vec<u8>> {
    std::thread::spawn(move || {
        let mut kept = Vec::new();
        let mut buf = vec![0u8; 64 * 1024];
        loop {
            let n = match r.read(&mut buf) {
                Ok(0) | Err(_) => break,
                Ok(n) => n,
            };
            if tail {
                kept.extend_from_slice(&buf[..n]);
                if kept.len() > keep {
                    kept.drain(..kept.len() - keep);
                }
            } else if kept.len() < keep {
                let room = keep - kept.len();
                kept.extend_from_slice(&buf[..n.min(room)]);
            }
        }
        kept
    })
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
