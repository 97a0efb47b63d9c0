//! The Foxglove protobuf messages of a recorded camera sequence (the one copy in `sadp-schemas`) and their FileDescriptorSets, embedded as MCAP schemas so that Foxglove, the
//! Rerun viewer and Python's `mcap-protobuf-support` read the file without our code.

pub(crate) use sadp_schemas::{CALIBRATION_FDS, FRAME_TRANSFORM_FDS, RAW_IMAGE_FDS, foxglove};

pub(crate) fn timestamp(t: f64) -> prost_types::Timestamp {
    let ns = log_time_ns(t);
    prost_types::Timestamp {
        seconds: (ns / 1_000_000_000) as i64,
        nanos: (ns % 1_000_000_000) as i32,
    }
}

/// Capture time in seconds → MCAP log time in nanoseconds (negative times clamp to 0).
pub(crate) fn log_time_ns(t: f64) -> u64 {
    if t.is_finite() && t > 0.0 {
        (t * 1e9).round().min(u64::MAX as f64) as u64
    } else {
        0
    }
}
