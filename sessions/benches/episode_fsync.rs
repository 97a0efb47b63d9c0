//! What the per-chunk `fsync` costs the episode writer (issue 17): the same steps written with
//! `WriterOptions::sync_chunks` on (the default: every closed chunk synced) and off (chunks
//! only handed to the OS), alternating, several rounds; steps/s, MB/s of file written, and the
//! per-step write time (median, p99, max: the step that closes a chunk pays its sync).
//!
//! `make bench-fsync` (`cargo bench --workspace --bench episode_fsync --profile dev --
//! [--steps N] [--rounds N] [--dir DIR]`): `name=value` lines, figures in docs/PERFORMANCE.md.
//! The files go to `--dir` (default: the target folder's temporary folder, on the build disk).
#![allow(clippy::unwrap_used, missing_docs)]

#[path = "../tests/common/mod.rs"]
mod common;

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use sadp_core::RgbImage;
use sadp_sessions::{EpisodeWriter, StepRecord, WriterOptions};

/// One timed episode: per-step write times, total time, file bytes.
struct Run {
    steps: Vec<Duration>,
    total: Duration,
    bytes: u64,
}

fn write(path: &Path, steps: &[StepRecord], sync_chunks: bool) -> Run {
    let options = WriterOptions {
        sync_chunks,
        ..WriterOptions::default()
    };
    let start = Instant::now();
    let mut w = EpisodeWriter::create_with_options(path, &common::meta(3), options).unwrap();
    let mut times = Vec::with_capacity(steps.len());
    for s in steps {
        let t = Instant::now();
        w.write_step(s).unwrap();
        times.push(t.elapsed());
    }
    // Both finish with one sync of the whole file (`finish` always syncs).
    w.finish(None).unwrap();
    let total = start.elapsed();
    let bytes = std::fs::metadata(path).unwrap().len();
    std::fs::remove_file(path).unwrap();
    Run {
        steps: times,
        total,
        bytes,
    }
}

fn quantile_ms(sorted: &[Duration], q: f64) -> f64 {
    let rank = ((q * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len());
    sorted[rank - 1].as_secs_f64() * 1e3
}

fn report(case: &str, sync: bool, runs: &[Run]) {
    let name = format!("{case}_{}", if sync { "fsync" } else { "nosync" });
    let steps: usize = runs.iter().map(|r| r.steps.len()).sum();
    let total: f64 = runs.iter().map(|r| r.total.as_secs_f64()).sum();
    let bytes: u64 = runs.iter().map(|r| r.bytes).sum();
    let mut all: Vec<Duration> = runs.iter().flat_map(|r| r.steps.iter().copied()).collect();
    all.sort();
    println!("{name}_steps_per_s={:.0}", steps as f64 / total);
    println!("{name}_mb_per_s={:.1}", bytes as f64 / total / 1e6);
    println!("{name}_step_median_ms={:.3}", quantile_ms(&all, 0.5));
    println!("{name}_step_p99_ms={:.3}", quantile_ms(&all, 0.99));
    println!("{name}_step_max_ms={:.3}", quantile_ms(&all, 1.0));
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let arg = |name: &str| {
        args.iter()
            .position(|a| a == name)
            .and_then(|i| args.get(i + 1))
            .cloned()
    };
    let number = |name: &str, default: u32| {
        arg(name).map_or(default, |v| {
            v.parse()
                .unwrap_or_else(|_| panic!("{name} {v:?} is not a whole number"))
        })
    };
    let n = number("--steps", 1000);
    let rounds = number("--rounds", 3);
    let dir =
        arg("--dir").map_or_else(|| PathBuf::from(env!("CARGO_TARGET_TMPDIR")), PathBuf::from);
    std::fs::create_dir_all(&dir).unwrap();
    let dir = tempfile::tempdir_in(&dir).unwrap();
    println!("dir={}", dir.path().display());
    println!("steps={n}");
    println!("rounds={rounds}");

    // 512-point clouds at 10 Hz (a chunk closes every second: 10 steps), and the same with a
    // 320 × 240 RGB image per step (incompressible noise, the worst case: a chunk closes at
    // 512 KiB, every 2–3 steps).
    let points: Vec<StepRecord> = (0..n).map(|i| common::step(3, i, 512, false)).collect();
    let mut g = common::Gen::new(9);
    let rgb: Vec<StepRecord> = points
        .iter()
        .map(|s| StepRecord {
            rgb: Some(RgbImage {
                width: 320,
                height: 240,
                data: (0..320 * 240 * 3)
                    .map(|_| (g.next_u64() & 0xff) as u8)
                    .collect(),
            }),
            ..s.clone()
        })
        .collect();
    for (case, steps) in [("points", &points), ("rgb320", &rgb)] {
        let mut runs = [Vec::new(), Vec::new()];
        for round in 0..rounds {
            for (k, sync) in [true, false].into_iter().enumerate() {
                let path = dir.path().join(format!("{case}-{round}-{sync}.mcap"));
                runs[k].push(write(&path, steps, sync));
            }
        }
        report(case, true, &runs[0]);
        report(case, false, &runs[1]);
    }
}
