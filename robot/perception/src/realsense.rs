//! [`RealSenseCamera`]: a RealSense D435 behind the [`Camera`] trait, through the supervised
//! Python sidecar `robot/perception/sidecar/realsense_stream.py` (embedded in the binary) that streams
//! aligned depth + colour, intrinsics, timestamps and the serial over loopback. Why a sidecar and
//! not a binding: see docs/ARCHITECTURE.md (Perception).

use std::io::{BufReader, Read};
use std::net::{SocketAddr, TcpStream};
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::sync::{Arc, Condvar, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;

use sadp_core::{Clock, DepthImage, RgbImage};

use super::PerceptionError;
use crate::bounded;
use sadp_robot::RobotError;
use sadp_robot::camera::{Camera, CameraFrame, Intrinsics};
use sadp_robot::kinematics::Transform;

/// The sidecar's source, run with `python -u -c`.
const SIDECAR: &str = include_str!("../sidecar/realsense_stream.py");

/// How to start the sidecar and what to ask of the camera.
#[derive(Debug, Clone, PartialEq)]
pub struct RealSenseConfig {
    /// Python with `pyrealsense2` (default: [`crate::default_python`]).
    pub python: PathBuf,
    pub width: u32,
    pub height: u32,
    pub fps: u32,
    /// Open this camera (default: the first attached).
    pub serial: Option<String>,
    /// Extra sidecar arguments (`--synthetic`, `--exit-after N` in tests).
    pub extra_args: Vec<String>,
    /// How long the sidecar may take to report ready.
    pub startup_timeout: Duration,
    /// How long `capture` waits for a frame newer than the last one.
    pub frame_timeout: Duration,
    /// Restarts after the sidecar dies before `capture` gives up for good.
    pub max_restarts: u32,
}

impl Default for RealSenseConfig {
    fn default() -> Self {
        Self {
            python: crate::default_python(),
            width: 640,
            height: 480,
            fps: 30,
            serial: None,
            extra_args: Vec::new(),
            startup_timeout: Duration::from_secs(15),
            frame_timeout: Duration::from_millis(500),
            max_restarts: 3,
        }
    }
}

#[derive(Debug, Clone, serde::Deserialize)]
struct Ready {
    port: u16,
    serial: String,
    #[serde(default)]
    model: String,
    width: u32,
    height: u32,
    fx: f64,
    fy: f64,
    ppx: f64,
    ppy: f64,
    depth_scale: f64,
}

/// The most bytes of the sidecar's ready line, of one of its stderr lines, and of a frame's JSON
/// header (each a short JSON object or message).
const MAX_LINE_BYTES: usize = 64 * 1024;
/// The largest image side the sidecar may announce (the D435's largest mode is 1920 × 1080).
const MAX_SIDE: u32 = 4096;
/// The most pixels of one image (4K UHD): bounds the two buffers allocated per frame.
const MAX_PIXELS: u64 = 3840 * 2160;

impl Ready {
    /// Refuses a ready line whose sizes or intrinsics no camera has, before anything is allocated
    /// from them.
    fn check(&self) -> Result<(), String> {
        let (w, h) = (self.width, self.height);
        if w == 0
            || h == 0
            || w > MAX_SIDE
            || h > MAX_SIDE
            || u64::from(w) * u64::from(h) > MAX_PIXELS
        {
            return Err(format!(
                "image size {w} x {h} is out of range (each side 1..={MAX_SIDE}, at most {MAX_PIXELS} pixels)"
            ));
        }
        for (name, v) in [
            ("fx", self.fx),
            ("fy", self.fy),
            ("depth_scale", self.depth_scale),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("{name} = {v} is not a positive number"));
            }
        }
        for (name, v) in [("ppx", self.ppx), ("ppy", self.ppy)] {
            if !v.is_finite() {
                return Err(format!("{name} = {v} is not finite"));
            }
        }
        Ok(())
    }
}

#[derive(serde::Deserialize)]
struct FrameHeader {
    seq: u64,
    t: f64,
    sent: f64,
}

#[derive(Default)]
struct Latest {
    frame: Option<(u64, CameraFrame)>,
    dead: Option<String>,
}

type Shared = Arc<(Mutex<Latest>, Condvar)>;

struct Session {
    child: Child,
    reader: Option<JoinHandle<()>>,
    shared: Shared,
    ready: Ready,
    stderr: Arc<Mutex<Vec<String>>>,
}

/// A RealSense camera streamed by the sidecar; the sidecar is restarted (and the restart
/// reported) when it dies.
pub struct RealSenseCamera {
    config: RealSenseConfig,
    clock: Arc<dyn Clock>,
    session: Session,
    last_seq: Option<u64>,
    restarts: u32,
}

impl std::fmt::Debug for RealSenseCamera {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RealSenseCamera")
            .field("serial", &self.session.ready.serial)
            .field("model", &self.session.ready.model)
            .field("restarts", &self.restarts)
            .finish_non_exhaustive()
    }
}

fn sidecar_err(m: impl Into<String>) -> PerceptionError {
    PerceptionError::Sidecar(m.into())
}

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

impl RealSenseCamera {
    /// Starts the sidecar and waits until it streams. With no camera attached this fails with
    /// the sidecar's one line, e.g. "no RealSense camera attached (pyrealsense2 found 0 devices)".
    pub fn open(config: RealSenseConfig, clock: Arc<dyn Clock>) -> Result<Self, PerceptionError> {
        let session = start(&config, &clock)?;
        Ok(Self {
            config,
            clock,
            session,
            last_seq: None,
            restarts: 0,
        })
    }

    /// The camera model the sidecar reported (e.g. "Intel RealSense D435").
    pub fn model(&self) -> &str {
        &self.session.ready.model
    }

    /// How many times the sidecar has been restarted.
    pub fn restarts(&self) -> u32 {
        self.restarts
    }

    fn restart(&mut self, why: String) -> PerceptionError {
        stop(&mut self.session);
        if self.restarts >= self.config.max_restarts {
            return sidecar_err(format!("{why}; gave up after {} restarts", self.restarts));
        }
        self.restarts += 1;
        match start(&self.config, &self.clock) {
            Ok(s) => {
                self.session = s;
                self.last_seq = None;
                sidecar_err(format!(
                    "{why}; restarted it ({} of {})",
                    self.restarts, self.config.max_restarts
                ))
            }
            Err(e) => sidecar_err(format!("{why}; restart failed: {e}")),
        }
    }
}

fn start(config: &RealSenseConfig, clock: &Arc<dyn Clock>) -> Result<Session, PerceptionError> {
    let mut cmd = Command::new(&config.python);
    cmd.arg("-u")
        .arg("-c")
        .arg(SIDECAR)
        .args(["--width", &config.width.to_string()])
        .args(["--height", &config.height.to_string()])
        .args(["--fps", &config.fps.to_string()])
        .args(&config.extra_args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    if let Some(s) = &config.serial {
        cmd.args(["--serial", s]);
    }
    let mut child = cmd.spawn().map_err(|e| {
        PerceptionError::NoCamera(format!(
            "cannot start the RealSense sidecar with {}: {e}",
            config.python.display()
        ))
    })?;
    let stderr = Arc::new(Mutex::new(Vec::<String>::new()));
    if let Some(err) = child.stderr.take() {
        let lines = stderr.clone();
        std::thread::spawn(move || {
            let mut err = BufReader::new(err);
            loop {
                let l = match bounded::read_line(&mut err, MAX_LINE_BYTES) {
                    Ok(Some(l)) => l,
                    Ok(None) => break,
                    Err(e) => format!("({e})"),
                };
                let mut g = lock(&lines);
                g.push(l);
                let n = g.len();
                if n > 20 {
                    g.drain(..n - 20);
                }
            }
        });
    }
    let Some(out) = child.stdout.take() else {
        return Err(sidecar_err("no stdout pipe"));
    };
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let line = bounded::read_line(&mut BufReader::new(out), MAX_LINE_BYTES)
            .unwrap_or_else(|e| Some(format!("{{\"error\": \"sidecar ready line: {e}\"}}")))
            .unwrap_or_default();
        let _ = tx.send(line);
    });
    let line = match rx.recv_timeout(config.startup_timeout) {
        Ok(l) => l,
        Err(_) => {
            let _ = child.kill();
            let _ = child.wait();
            return Err(sidecar_err(format!(
                "no ready line within {:.0} s",
                config.startup_timeout.as_secs_f64()
            )));
        }
    };
    let value: serde_json::Value = match serde_json::from_str(line.trim()) {
        Ok(v) => v,
        Err(_) => {
            let status = child.wait().ok();
            let tail = lock(&stderr).last().cloned().unwrap_or_default();
            return Err(sidecar_err(format!(
                "exited ({}) before reporting ready: {tail}",
                status.map_or("unknown status".into(), |s| s.to_string())
            )));
        }
    };
    if let Some(e) = value.get("error").and_then(|e| e.as_str()) {
        let _ = child.wait();
        return Err(PerceptionError::NoCamera(e.to_string()));
    }
    let ready: Ready = serde_json::from_value(value)
        .map_err(|e| sidecar_err(format!("bad ready line {line:.200}: {e}")))?;
    if let Err(e) = ready.check() {
        let _ = child.kill();
        let _ = child.wait();
        return Err(sidecar_err(format!("bad ready line: {e}")));
    }
    let addr = SocketAddr::from(([127, 0, 0, 1], ready.port));
    let stream = TcpStream::connect_timeout(&addr, config.startup_timeout)
        .map_err(|e| sidecar_err(format!("cannot connect to {addr}: {e}")))?;
    let shared: Shared = Arc::new((Mutex::new(Latest::default()), Condvar::new()));
    let reader = {
        let (shared, ready, clock) = (shared.clone(), ready.clone(), clock.clone());
        std::thread::spawn(move || read_frames(stream, &ready, &*clock, &shared))
    };
    Ok(Session {
        child,
        reader: Some(reader),
        shared,
        ready,
        stderr,
    })
}

fn stop(s: &mut Session) {
    let _ = s.child.kill();
    let _ = s.child.wait();
    if let Some(r) = s.reader.take() {
        let _ = r.join();
    }
}

/// Reads frames until the stream ends; keeps only the newest.
fn read_frames(mut stream: TcpStream, ready: &Ready, clock: &dyn Clock, shared: &Shared) {
    let (w, h) = (ready.width as usize, ready.height as usize);
    let intrinsics = Intrinsics {
        width: ready.width,
        height: ready.height,
        fx: ready.fx,
        fy: ready.fy,
        // librealsense puts pixel i's centre at i; ours at i + 0.5.
        cx: ready.ppx + 0.5,
        cy: ready.ppy + 0.5,
    };
    let mut depth_raw = vec![0u8; w * h * 2];
    let result = (|| -> Result<(), String> {
        loop {
            let header = read_header(&mut stream)?;
            stream
                .read_exact(&mut depth_raw)
                .map_err(|e| e.to_string())?;
            let mut rgb = vec![0u8; w * h * 3];
            stream.read_exact(&mut rgb).map_err(|e| e.to_string())?;
            let scale = ready.depth_scale as f32;
            let depth = depth_raw
                .chunks_exact(2)
                .map(|c| f32::from(u16::from_le_bytes([c[0], c[1]])) * scale)
                .collect();
            // The frame's age when sent, carried over to our clock.
            let age = (header.sent - header.t).max(0.0);
            let frame = CameraFrame {
                rgb: RgbImage {
                    width: ready.width,
                    height: ready.height,
                    data: rgb,
                },
                depth: DepthImage {
                    width: ready.width,
                    height: ready.height,
                    data: depth,
                },
                object_ids: Vec::new(),
                intrinsics,
                extrinsics: Transform::IDENTITY,
                t: clock.now() - age,
            };
            let (m, cv) = &**shared;
            lock(m).frame = Some((header.seq, frame));
            cv.notify_all();
        }
    })();
    let (m, cv) = &**shared;
    lock(m).dead = Some(match result {
        Ok(()) => "stream ended".into(),
        Err(e) => e,
    });
    cv.notify_all();
}

/// One frame's JSON header: a little-endian `u32` length (at most [`MAX_LINE_BYTES`], checked
/// before anything is allocated) and the JSON.
fn read_header(stream: &mut impl Read) -> Result<FrameHeader, String> {
    let mut len = [0u8; 4];
    stream.read_exact(&mut len).map_err(|e| e.to_string())?;
    let len = u32::from_le_bytes(len);
    if len as usize > MAX_LINE_BYTES {
        return Err(format!(
            "frame header length {len} is more than {MAX_LINE_BYTES} bytes (stream out of step?)"
        ));
    }
    let mut header = vec![0u8; len as usize];
    stream.read_exact(&mut header).map_err(|e| e.to_string())?;
    serde_json::from_slice(&header).map_err(|e| format!("bad frame header: {e}"))
}

impl Camera for RealSenseCamera {
    fn capture(&mut self) -> Result<CameraFrame, RobotError> {
        let shared = self.session.shared.clone();
        let (m, cv) = &*shared;
        let last = self.last_seq;
        let g = lock(m);
        let (g, _) = cv
            .wait_timeout_while(g, self.config.frame_timeout, |l| {
                l.dead.is_none() && l.frame.as_ref().is_none_or(|(s, _)| Some(*s) == last)
            })
            .unwrap_or_else(|e| e.into_inner());
        if let Some((seq, f)) = g.frame.as_ref().filter(|(s, _)| Some(*s) != last) {
            self.last_seq = Some(*seq);
            return Ok(f.clone());
        }
        if let Some(dead) = g.dead.clone() {
            drop(g);
            let status = self
                .session
                .child
                .wait()
                .map(|s| s.to_string())
                .unwrap_or_default();
            let tail = lock(&self.session.stderr)
                .last()
                .cloned()
                .unwrap_or_default();
            let why = format!(
                "RealSense {} sidecar died ({status}; {dead}): {tail}",
                self.session.ready.serial
            );
            return Err(self.restart(why).into());
        }
        Err(PerceptionError::Stale(format!(
            "no new frame from RealSense {} within {:.2} s",
            self.session.ready.serial,
            self.config.frame_timeout.as_secs_f64()
        ))
        .into())
    }

    fn serial(&self) -> Option<String> {
        Some(self.session.ready.serial.clone())
    }
}

impl Drop for RealSenseCamera {
    fn drop(&mut self) {
        stop(&mut self.session);
    }
}

#[cfg(test)]
mod limits {
    use super::*;

    fn ready(width: u32, height: u32) -> Ready {
        Ready {
            port: 1,
            serial: "123".into(),
            model: String::new(),
            width,
            height,
            fx: 600.0,
            fy: 600.0,
            ppx: 320.0,
            ppy: 240.0,
            depth_scale: 0.001,
        }
    }

    #[test]
    fn a_huge_frame_header_length_from_the_sidecar_is_refused_before_allocating() {
        let mut wire = u32::MAX.to_le_bytes().to_vec();
        wire.extend_from_slice(b"{}");
        let err = read_header(&mut wire.as_slice()).err().unwrap();
        assert!(
            err.contains("4294967295") && err.contains("more than 65536"),
            "{err}"
        );
        let json = br#"{"seq": 4, "t": 1.5, "sent": 1.51}"#;
        let mut wire = (json.len() as u32).to_le_bytes().to_vec();
        wire.extend_from_slice(json);
        assert_eq!(read_header(&mut wire.as_slice()).unwrap().seq, 4);
    }

    #[test]
    fn a_ready_line_with_an_impossible_image_size_is_refused() {
        assert!(ready(640, 480).check().is_ok());
        assert!(ready(1920, 1080).check().is_ok());
        for (w, h) in [(0, 480), (65_535, 65_535), (4096, 4096), (1, 100_000)] {
            let err = ready(w, h).check().unwrap_err();
            assert!(err.contains(&format!("{w} x {h}")), "{err}");
        }
        let mut r = ready(640, 480);
        r.depth_scale = f64::NAN;
        assert!(r.check().unwrap_err().contains("depth_scale"));
    }
}
