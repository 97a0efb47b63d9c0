//! Writes the 200-frame, 512-point fixture episode used by `tests/python/test_episode_mcap.py`,
//! plus `<path>.expected.json` with what a reader must find (computed from the source values).
//!
//! `cargo run -p sadp-sessions --example episode_fixture -- OUT.mcap`
#![allow(clippy::unwrap_used)]

#[path = "../tests/common/mod.rs"]
mod common;

use sha2::{Digest, Sha256};

fn main() {
    let Some(path) = std::env::args_os().nth(1).map(std::path::PathBuf::from) else {
        eprintln!("usage: episode_fixture OUT.mcap");
        std::process::exit(2);
    };
    let (seed, n, points) = (7u64, 200u32, 512usize);
    common::write_episode(&path, seed, n, points);
    let mut point_hash = Sha256::new();
    let mut steps = Vec::new();
    for i in 0..n {
        let s = common::step(seed, i, points, i.is_multiple_of(10));
        for p in &s.target_points {
            for v in p {
                point_hash.update(v.to_le_bytes());
            }
        }
        if i < 3 || i == n - 1 {
            steps.push(serde_json::json!({
                "step": i,
                "t": s.frame.t,
                "proprio": s.frame.proprio,
                "action": s.frame.action,
                "subgoal_index": s.frame.subgoal_index,
                "p_t": s.frame.p_t,
                "source": s.frame.source.as_str(),
                "tcp": s.tcp.to_array(),
            }));
        }
    }
    let mut meta = common::meta(seed);
    meta.success = Some(true);
    let expected = serde_json::json!({
        "n_frames": n,
        "n_points": points,
        "n_rgb": (0..n).filter(|i| i.is_multiple_of(10)).count(),
        "n_events": (0..n).filter(|i| i.is_multiple_of(50)).count(),
        "points_sha256": hex::encode(point_hash.finalize()),
        "steps": steps,
        "metadata": meta.to_metadata(),
    });
    let mut sidecar = path.clone().into_os_string();
    sidecar.push(".expected.json");
    std::fs::write(sidecar, serde_json::to_string_pretty(&expected).unwrap()).unwrap();
}
