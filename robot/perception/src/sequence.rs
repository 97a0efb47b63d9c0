//! Recorded camera sequences: an MCAP file of aligned RGB-D frames in Foxglove schemas, written
//! by [`SequenceWriter`] (from any [`Camera`], e.g. the simulator's) and read back by
//! [`read_sequence`] for [`super::ReplayCamera`].
//!
//! Channels (one message of each per frame, sharing the frame's log time and sequence number):
//! `/camera/color` (`foxglove.RawImage`, `rgb8`), `/camera/depth` (`foxglove.RawImage`, `32FC1`
//! metres along the optical axis; `16UC1` millimetres is also read), `/camera/object_ids`
//! (`foxglove.RawImage`, `16UC1`, optional: the simulator's ground truth),
//! `/camera/calibration` (`foxglove.CameraCalibration`, ROS pixel convention), `/tf`
//! (`foxglove.FrameTransform` `base` → `camera`). Metadata `sadp.camera`: `serial`.

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use mcap::records::{MessageHeader, Metadata};
use mcap::{Compression, WriteOptions, Writer};
use prost::Message;
use sadp_core::{DepthImage, RgbImage};

use super::PerceptionError;
use super::schemas::{self, foxglove};
use sadp_robot::camera::{Camera, CameraFrame, Intrinsics};
use sadp_robot::kinematics::{Transform, matrix_to_quaternion};

pub(crate) const TOPIC_COLOR: &str = "/camera/color";
pub(crate) const TOPIC_DEPTH: &str = "/camera/depth";
pub(crate) const TOPIC_IDS: &str = "/camera/object_ids";
pub(crate) const TOPIC_CALIBRATION: &str = "/camera/calibration";
pub(crate) const TOPIC_TF: &str = "/tf";
const METADATA: &str = "sadp.camera";
const BASE_FRAME: &str = "base";
const CAMERA_FRAME: &str = "camera";

/// A recorded sequence read back: the camera's serial and its frames in time order.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordedSequence {
    pub serial: String,
    pub frames: Vec<CameraFrame>,
}

/// Writes a camera sequence file (never overwrites an existing file).
pub struct SequenceWriter {
    path: PathBuf,
    mcap: Writer<BufWriter<File>>,
    channels: HashMap<&'static str, u16>,
    frames: u32,
    buf: Vec<u8>,
}

impl std::fmt::Debug for SequenceWriter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SequenceWriter")
            .field("path", &self.path)
            .field("frames", &self.frames)
            .finish_non_exhaustive()
    }
}

fn file_err(path: &Path, e: impl std::fmt::Display) -> PerceptionError {
    PerceptionError::File {
        path: path.display().to_string(),
        reason: e.to_string(),
    }
}

impl SequenceWriter {
    /// Creates `path` for the camera with `serial`.
    pub fn create(path: &Path, serial: &str) -> Result<Self, PerceptionError> {
        let file = File::create_new(path).map_err(|e| file_err(path, e))?;
        let opts = WriteOptions::new()
            .compression(Some(Compression::Zstd))
            .compression_level(1)
            .compression_threads(0)
            .profile("")
            .library(sadp_core::RECORDER_VERSION);
        let err = |e| file_err(path, e);
        let mut mcap = opts.create(BufWriter::new(file)).map_err(err)?;
        mcap.write_metadata(&Metadata {
            name: METADATA.into(),
            metadata: BTreeMap::from([("serial".to_string(), serial.to_string())]),
        })
        .map_err(err)?;
        let mut channels = HashMap::new();
        for (topic, schema, fds) in [
            (TOPIC_COLOR, "foxglove.RawImage", schemas::RAW_IMAGE_FDS),
            (TOPIC_DEPTH, "foxglove.RawImage", schemas::RAW_IMAGE_FDS),
            (TOPIC_IDS, "foxglove.RawImage", schemas::RAW_IMAGE_FDS),
            (
                TOPIC_CALIBRATION,
                "foxglove.CameraCalibration",
                schemas::CALIBRATION_FDS,
            ),
            (
                TOPIC_TF,
                "foxglove.FrameTransform",
                schemas::FRAME_TRANSFORM_FDS,
            ),
        ] {
            let s = mcap.add_schema(schema, "protobuf", fds).map_err(err)?;
            let c = mcap
                .add_channel(s, topic, "protobuf", &BTreeMap::new())
                .map_err(err)?;
            channels.insert(topic, c);
        }
        Ok(Self {
            path: path.to_path_buf(),
            mcap,
            channels,
            frames: 0,
            buf: Vec::new(),
        })
    }

    /// Appends one frame (its `t` is the log time; `object_ids` is written when present).
    pub fn write(&mut self, frame: &CameraFrame) -> Result<(), PerceptionError> {
        let k = frame.intrinsics;
        let n = k.width as usize * k.height as usize;
        if frame.depth.data.len() != n || frame.rgb.data.len() != 3 * n {
            return Err(file_err(
                &self.path,
                format!(
                    "frame at t={} has {} depth / {} colour bytes for {}x{}",
                    frame.t,
                    frame.depth.data.len(),
                    frame.rgb.data.len(),
                    k.width,
                    k.height
                ),
            ));
        }
        let ts = Some(schemas::timestamp(frame.t));
        let image = |encoding: &str, bpp: u32, data: Vec<u8>| foxglove::RawImage {
            timestamp: ts,
            frame_id: CAMERA_FRAME.into(),
            width: k.width,
            height: k.height,
            encoding: encoding.into(),
            step: k.width.saturating_mul(bpp),
            data,
        };
        let mut msgs: Vec<(&str, Vec<u8>)> = vec![
            (
                TOPIC_COLOR,
                image("rgb8", 3, frame.rgb.data.clone()).encode_to_vec(),
            ),
            (
                TOPIC_DEPTH,
                image(
                    "32FC1",
                    4,
                    frame
                        .depth
                        .data
                        .iter()
                        .flat_map(|d| d.to_le_bytes())
                        .collect(),
                )
                .encode_to_vec(),
            ),
            (TOPIC_CALIBRATION, calibration(k, ts).encode_to_vec()),
            (TOPIC_TF, transform(&frame.extrinsics, ts).encode_to_vec()),
        ];
        if frame.object_ids.len() == n {
            let ids = frame
                .object_ids
                .iter()
                .flat_map(|d| d.to_le_bytes())
                .collect();
            msgs.push((TOPIC_IDS, image("16UC1", 2, ids).encode_to_vec()));
        }
        let t_ns = schemas::log_time_ns(frame.t);
        for (topic, data) in msgs {
            self.buf = data;
            let header = MessageHeader {
                channel_id: self.channels[topic],
                sequence: self.frames,
                log_time: t_ns,
                publish_time: t_ns,
            };
            self.mcap
                .write_to_known_channel(&header, &self.buf)
                .map_err(|e| file_err(&self.path, e))?;
        }
        self.frames += 1;
        Ok(())
    }

    /// Captures `n` frames from `camera`, calling `between` after each (e.g. to step a
    /// simulator), and writes them.
    pub fn record(
        &mut self,
        camera: &mut dyn Camera,
        n: usize,
        mut between: impl FnMut(usize) -> Result<(), sadp_robot::RobotError>,
    ) -> Result<(), sadp_robot::RobotError> {
        for i in 0..n {
            let f = camera.capture()?;
            self.write(&f)?;
            between(i)?;
        }
        Ok(())
    }

    /// Closes the file (summary and indexes); returns the number of frames written.
    pub fn finish(mut self) -> Result<u32, PerceptionError> {
        self.mcap.finish().map_err(|e| file_err(&self.path, e))?;
        Ok(self.frames)
    }
}

fn calibration(k: Intrinsics, ts: Option<prost_types::Timestamp>) -> foxglove::CameraCalibration {
    // Our intrinsics put pixel i's centre at i + 0.5; ROS/Foxglove put it at i.
    let (cx, cy) = (k.cx - 0.5, k.cy - 0.5);
    foxglove::CameraCalibration {
        timestamp: ts,
        frame_id: CAMERA_FRAME.into(),
        width: k.width,
        height: k.height,
        distortion_model: "plumb_bob".into(),
        d: vec![0.0; 5],
        k: vec![k.fx, 0.0, cx, 0.0, k.fy, cy, 0.0, 0.0, 1.0],
        r: vec![1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        p: vec![k.fx, 0.0, cx, 0.0, 0.0, k.fy, cy, 0.0, 0.0, 0.0, 1.0, 0.0],
    }
}

fn transform(t: &Transform, ts: Option<prost_types::Timestamp>) -> foxglove::FrameTransform {
    let q = matrix_to_quaternion(&t.rotation);
    foxglove::FrameTransform {
        timestamp: ts,
        parent_frame_id: BASE_FRAME.into(),
        child_frame_id: CAMERA_FRAME.into(),
        translation: Some(foxglove::Vector3 {
            x: t.translation[0],
            y: t.translation[1],
            z: t.translation[2],
        }),
        rotation: Some(foxglove::Quaternion {
            x: q[0],
            y: q[1],
            z: q[2],
            w: q[3],
        }),
    }
}

#[derive(Default)]
struct Partial {
    t: f64,
    rgb: Option<RgbImage>,
    depth: Option<Vec<f32>>,
    ids: Option<Vec<u16>>,
    intrinsics: Option<Intrinsics>,
    pose: Option<Transform>,
}

/// Reads a whole sequence file. Errors name the file and the frame or message at fault.
pub fn read_sequence(path: &Path) -> Result<RecordedSequence, PerceptionError> {
    let bytes = std::fs::read(path).map_err(|e| file_err(path, e))?;
    let bad = |reason: String| PerceptionError::Format {
        path: path.display().to_string(),
        reason,
    };
    let mut serial = None;
    if let Ok(Some(summary)) = mcap::Summary::read(&bytes) {
        for idx in &summary.metadata_indexes {
            if idx.name == METADATA
                && let Ok(m) = mcap::read::metadata(&bytes, idx)
            {
                serial = m.metadata.get("serial").cloned();
            }
        }
    }
    let serial = serial.ok_or_else(|| {
        bad(format!(
            "no `{METADATA}` metadata with a serial: not a camera sequence"
        ))
    })?;
    let mut parts: BTreeMap<u32, Partial> = BTreeMap::new();
    let stream = mcap::MessageStream::new(&bytes).map_err(|e| bad(e.to_string()))?;
    for msg in stream {
        let msg = msg.map_err(|e| bad(e.to_string()))?;
        let p = parts.entry(msg.sequence).or_default();
        p.t = msg.log_time as f64 * 1e-9;
        let at = |what: &str, e: String| bad(format!("frame {} {what}: {e}", msg.sequence));
        match msg.channel.topic.as_str() {
            TOPIC_COLOR => p.rgb = Some(decode_rgb(&msg.data).map_err(|e| at(TOPIC_COLOR, e))?),
            TOPIC_DEPTH => {
                p.depth = Some(decode_depth(&msg.data).map_err(|e| at(TOPIC_DEPTH, e))?);
            }
            TOPIC_IDS => p.ids = Some(decode_ids(&msg.data).map_err(|e| at(TOPIC_IDS, e))?),
            TOPIC_CALIBRATION => {
                let c = foxglove::CameraCalibration::decode(&*msg.data)
                    .map_err(|e| at(TOPIC_CALIBRATION, e.to_string()))?;
                if c.k.len() != 9 || c.k.iter().any(|v| !v.is_finite()) || c.k[0] <= 0.0 {
                    return Err(at(TOPIC_CALIBRATION, format!("bad K {:?}", c.k)));
                }
                p.intrinsics = Some(Intrinsics {
                    width: c.width,
                    height: c.height,
                    fx: c.k[0],
                    fy: c.k[4],
                    cx: c.k[2] + 0.5,
                    cy: c.k[5] + 0.5,
                });
            }
            TOPIC_TF => {
                let f = foxglove::FrameTransform::decode(&*msg.data)
                    .map_err(|e| at(TOPIC_TF, e.to_string()))?;
                let (Some(tr), Some(q)) = (f.translation, f.rotation) else {
                    return Err(at(TOPIC_TF, "missing translation or rotation".into()));
                };
                p.pose = Some(Transform::from_position_quaternion(
                    [tr.x, tr.y, tr.z],
                    [q.x, q.y, q.z, q.w],
                ));
            }
            _ => {}
        }
    }
    let mut frames = Vec::with_capacity(parts.len());
    for (seq, p) in parts {
        let missing = |what: &str| bad(format!("frame {seq} has no {what} message"));
        let rgb = p.rgb.ok_or_else(|| missing(TOPIC_COLOR))?;
        let depth = p.depth.ok_or_else(|| missing(TOPIC_DEPTH))?;
        let k = p.intrinsics.ok_or_else(|| missing(TOPIC_CALIBRATION))?;
        let pose = p.pose.ok_or_else(|| missing(TOPIC_TF))?;
        let n = k.width as usize * k.height as usize;
        let ids = p.ids.unwrap_or_default();
        if rgb.width != k.width
            || rgb.height != k.height
            || depth.len() != n
            || !(ids.is_empty() || ids.len() == n)
        {
            return Err(bad(format!(
                "frame {seq}: image sizes differ from the calibration's {}x{}",
                k.width, k.height
            )));
        }
        frames.push(CameraFrame {
            rgb,
            depth: DepthImage {
                width: k.width,
                height: k.height,
                data: depth,
            },
            object_ids: ids,
            intrinsics: k,
            extrinsics: pose,
            t: p.t,
        });
    }
    Ok(RecordedSequence { serial, frames })
}

fn decode_image(
    data: &[u8],
    want: &[(&str, usize)],
) -> Result<(foxglove::RawImage, usize), String> {
    let m = foxglove::RawImage::decode(data).map_err(|e| e.to_string())?;
    let Some(&(_, bpp)) = want.iter().find(|(e, _)| *e == m.encoding) else {
        return Err(format!(
            "encoding `{}`, expected one of {:?}",
            m.encoding,
            want.iter().map(|w| w.0).collect::<Vec<_>>()
        ));
    };
    let row = m.width as usize * bpp;
    if (m.step as usize) != row || m.data.len() != row * m.height as usize {
        return Err(format!(
            "{} bytes with step {} for {}x{} {}",
            m.data.len(),
            m.step,
            m.width,
            m.height,
            m.encoding
        ));
    }
    Ok((m, bpp))
}

fn decode_rgb(data: &[u8]) -> Result<RgbImage, String> {
    let (m, _) = decode_image(data, &[("rgb8", 3)])?;
    Ok(RgbImage {
        width: m.width,
        height: m.height,
        data: m.data,
    })
}

fn decode_depth(data: &[u8]) -> Result<Vec<f32>, String> {
    let (m, _) = decode_image(data, &[("32FC1", 4), ("16UC1", 2)])?;
    let d: Vec<f32> = if m.encoding == "32FC1" {
        m.data
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .map(|v| if v.is_finite() && v > 0.0 { v } else { 0.0 })
            .collect()
    } else {
        m.data
            .chunks_exact(2)
            .map(|c| u16::from_le_bytes([c[0], c[1]]) as f32 * 1e-3)
            .collect()
    };
    Ok(d)
}

fn decode_ids(data: &[u8]) -> Result<Vec<u16>, String> {
    let (m, _) = decode_image(data, &[("16UC1", 2)])?;
    Ok(m.data
        .chunks_exact(2)
        .map(|c| u16::from_le_bytes([c[0], c[1]]))
        .collect())
}
