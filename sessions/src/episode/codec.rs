//! Conversions between the domain types and the protobuf messages of the episode file.

use prost::Message;
use sadp_core::{ACTION_DIM, Frame, FrameSource, Pose, RgbImage};

use super::schemas::{foxglove, sadp};
use super::{CAMERA_FRAME_ID, EventLevel, WORLD_FRAME_ID};

/// Bytes per point in `/sadp/target_points`: x, y, z as little-endian f32.
pub(crate) const POINT_STRIDE: u32 = 12;

/// Episode time in seconds → MCAP log time in nanoseconds (negative times clamp to 0).
pub(crate) fn log_time_ns(t: f64) -> u64 {
    if t.is_finite() && t > 0.0 {
        (t * 1e9).round().min(u64::MAX as f64) as u64
    } else {
        0
    }
}

pub(crate) fn timestamp(t_ns: u64) -> prost_types::Timestamp {
    prost_types::Timestamp {
        seconds: (t_ns / 1_000_000_000) as i64,
        nanos: (t_ns % 1_000_000_000) as i32,
    }
}

pub(crate) fn encode_frame(frame: &Frame, t_ns: u64, buf: &mut Vec<u8>) {
    let source = match frame.source {
        FrameSource::Policy => sadp::frame::Source::Policy,
        FrameSource::Teleop => sadp::frame::Source::Teleop,
        FrameSource::Script => sadp::frame::Source::Script,
    };
    let msg = sadp::Frame {
        timestamp: Some(timestamp(t_ns)),
        step: frame.step,
        t: frame.t,
        proprio: frame.proprio.clone(),
        action: frame.action.to_vec(),
        subgoal_index: frame.subgoal_index,
        p_t: frame.p_t,
        source: source as i32,
    };
    buf.clear();
    msg.encode(buf).unwrap_or_default();
}

pub(crate) fn decode_frame(data: &[u8]) -> Result<Frame, String> {
    let msg = sadp::Frame::decode(data).map_err(|e| format!("sadp.Frame does not decode: {e}"))?;
    let action: [f32; ACTION_DIM] = msg.action.as_slice().try_into().map_err(|_| {
        format!(
            "sadp.Frame step {}: action has {} values, expected {ACTION_DIM}",
            msg.step,
            msg.action.len()
        )
    })?;
    let source = match sadp::frame::Source::try_from(msg.source) {
        Ok(sadp::frame::Source::Policy) => FrameSource::Policy,
        Ok(sadp::frame::Source::Teleop) => FrameSource::Teleop,
        Ok(sadp::frame::Source::Script) => FrameSource::Script,
        _ => {
            return Err(format!(
                "sadp.Frame step {}: unknown source {}",
                msg.step, msg.source
            ));
        }
    };
    Ok(Frame {
        step: msg.step,
        t: msg.t,
        proprio: msg.proprio,
        action,
        subgoal_index: msg.subgoal_index,
        p_t: msg.p_t,
        source,
    })
}

fn pose_msg(p: &Pose) -> foxglove::Pose {
    let [x, y, z] = p.position;
    let [qx, qy, qz, qw] = p.orientation;
    foxglove::Pose {
        position: Some(foxglove::Vector3 { x, y, z }),
        orientation: Some(foxglove::Quaternion {
            x: qx,
            y: qy,
            z: qz,
            w: qw,
        }),
    }
}

fn pose_from_msg(p: Option<foxglove::Pose>) -> Result<Pose, String> {
    let p = p.ok_or("pose missing")?;
    let v = p.position.ok_or("pose.position missing")?;
    let q = p.orientation.ok_or("pose.orientation missing")?;
    // Bit-exact: the stored quaternion is used as it is, not re-normalised.
    Ok(Pose {
        position: [v.x, v.y, v.z],
        orientation: [q.x, q.y, q.z, q.w],
    })
}

pub(crate) fn encode_points(points: &[[f32; 3]], t_ns: u64, buf: &mut Vec<u8>) {
    let field = |name: &str, offset: u32| foxglove::PackedElementField {
        name: name.into(),
        offset,
        r#type: foxglove::packed_element_field::NumericType::Float32 as i32,
    };
    let mut data = Vec::with_capacity(points.len() * POINT_STRIDE as usize);
    for p in points {
        for v in p {
            data.extend_from_slice(&v.to_le_bytes());
        }
    }
    let msg = foxglove::PointCloud {
        timestamp: Some(timestamp(t_ns)),
        frame_id: WORLD_FRAME_ID.into(),
        pose: Some(pose_msg(&Pose::IDENTITY)),
        point_stride: POINT_STRIDE,
        fields: vec![field("x", 0), field("y", 4), field("z", 8)],
        data,
    };
    buf.clear();
    msg.encode(buf).unwrap_or_default();
}

pub(crate) fn decode_points(data: &[u8]) -> Result<Vec<[f32; 3]>, String> {
    let msg = foxglove::PointCloud::decode(data)
        .map_err(|e| format!("foxglove.PointCloud does not decode: {e}"))?;
    let stride = msg.point_stride as usize;
    let offset_of = |name: &str| {
        msg.fields
            .iter()
            .find(|f| f.name == name)
            .filter(|f| f.r#type == foxglove::packed_element_field::NumericType::Float32 as i32)
            .map(|f| f.offset as usize)
            .ok_or_else(|| format!("foxglove.PointCloud: no float32 field `{name}`"))
    };
    let (ox, oy, oz) = (offset_of("x")?, offset_of("y")?, offset_of("z")?);
    if stride < 4 || [ox, oy, oz].iter().any(|o| o + 4 > stride) || msg.data.len() % stride != 0 {
        return Err(format!(
            "foxglove.PointCloud: {} data bytes do not fit point_stride {stride}",
            msg.data.len()
        ));
    }
    let f = |chunk: &[u8], o: usize| {
        f32::from_le_bytes([chunk[o], chunk[o + 1], chunk[o + 2], chunk[o + 3]])
    };
    Ok(msg
        .data
        .chunks_exact(stride)
        .map(|c| [f(c, ox), f(c, oy), f(c, oz)])
        .collect())
}

pub(crate) fn encode_tcp(tcp: &Pose, t_ns: u64, buf: &mut Vec<u8>) {
    let msg = foxglove::PoseInFrame {
        timestamp: Some(timestamp(t_ns)),
        frame_id: WORLD_FRAME_ID.into(),
        pose: Some(pose_msg(tcp)),
    };
    buf.clear();
    msg.encode(buf).unwrap_or_default();
}

pub(crate) fn decode_tcp(data: &[u8]) -> Result<Pose, String> {
    let msg = foxglove::PoseInFrame::decode(data)
        .map_err(|e| format!("foxglove.PoseInFrame does not decode: {e}"))?;
    pose_from_msg(msg.pose).map_err(|e| format!("foxglove.PoseInFrame: {e}"))
}

pub(crate) fn encode_rgb(img: &RgbImage, t_ns: u64, buf: &mut Vec<u8>) {
    let msg = foxglove::RawImage {
        timestamp: Some(timestamp(t_ns)),
        frame_id: CAMERA_FRAME_ID.into(),
        width: img.width,
        height: img.height,
        encoding: "rgb8".into(),
        step: img.width.saturating_mul(3),
        data: img.data.clone(),
    };
    buf.clear();
    msg.encode(buf).unwrap_or_default();
}

pub(crate) fn decode_rgb(data: &[u8]) -> Result<RgbImage, String> {
    let msg = foxglove::RawImage::decode(data)
        .map_err(|e| format!("foxglove.RawImage does not decode: {e}"))?;
    if msg.encoding != "rgb8" {
        return Err(format!(
            "foxglove.RawImage: encoding `{}`, expected rgb8",
            msg.encoding
        ));
    }
    let row = msg.width as usize * 3;
    let step = msg.step as usize;
    if step < row || msg.data.len() < step * msg.height as usize {
        return Err(format!(
            "foxglove.RawImage: {} bytes for {}x{} with step {step}",
            msg.data.len(),
            msg.width,
            msg.height
        ));
    }
    let data = if step == row {
        msg.data[..row * msg.height as usize].to_vec()
    } else {
        msg.data
            .chunks(step)
            .take(msg.height as usize)
            .flat_map(|r| r[..row].to_vec())
            .collect()
    };
    Ok(RgbImage {
        width: msg.width,
        height: msg.height,
        data,
    })
}

pub(crate) fn encode_event(level: EventLevel, text: &str, t_ns: u64, buf: &mut Vec<u8>) {
    use foxglove::log::Level;
    let level = match level {
        EventLevel::Debug => Level::Debug,
        EventLevel::Info => Level::Info,
        EventLevel::Warning => Level::Warning,
        EventLevel::Error => Level::Error,
        EventLevel::Fatal => Level::Fatal,
    };
    let msg = foxglove::Log {
        timestamp: Some(timestamp(t_ns)),
        level: level as i32,
        message: text.into(),
        name: "sadp".into(),
        file: String::new(),
        line: 0,
    };
    buf.clear();
    msg.encode(buf).unwrap_or_default();
}

pub(crate) fn decode_event(data: &[u8]) -> Result<(EventLevel, String, u64), String> {
    use foxglove::log::Level;
    let msg =
        foxglove::Log::decode(data).map_err(|e| format!("foxglove.Log does not decode: {e}"))?;
    let level = match Level::try_from(msg.level) {
        Ok(Level::Debug) => EventLevel::Debug,
        Ok(Level::Info) | Ok(Level::Unknown) => EventLevel::Info,
        Ok(Level::Warning) => EventLevel::Warning,
        Ok(Level::Error) => EventLevel::Error,
        Ok(Level::Fatal) => EventLevel::Fatal,
        Err(_) => return Err(format!("foxglove.Log: unknown level {}", msg.level)),
    };
    let ts = msg.timestamp.unwrap_or_default();
    let t_ns = (ts.seconds.max(0) as u64) * 1_000_000_000 + ts.nanos.max(0) as u64;
    Ok((level, msg.message, t_ns))
}
