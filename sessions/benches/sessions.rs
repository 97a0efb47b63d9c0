//! Benchmarks of issue 2: recording frames with 512-point clouds (target ≥ 5,000 frames/s),
//! opening and indexing a 1,000-frame episode (≤ 20 ms), exporting 30 episodes × 100 frames
//! (≤ 2 s). `cargo bench -p sadp-sessions --bench sessions`
#![allow(clippy::unwrap_used, missing_docs)]

#[path = "../tests/common/mod.rs"]
mod common;

use std::time::Duration;

use criterion::{BatchSize, Criterion, Throughput, criterion_group, criterion_main};
use sadp_core::HashTestEncoder;
use sadp_sessions::{EpisodeReader, EpisodeWriter, export_training_set};

fn write_frames(c: &mut Criterion) {
    const FRAMES: u32 = 1000;
    let steps: Vec<_> = (0..FRAMES)
        .map(|i| common::step(5, i, 512, false))
        .collect();
    let dir = tempfile::tempdir().unwrap();
    let mut n = 0u64;
    let mut group = c.benchmark_group("episode_write");
    group.throughput(Throughput::Elements(u64::from(FRAMES)));
    group.sample_size(20);
    group.bench_function("1000_frames_512_points", |b| {
        b.iter_batched(
            || {
                n += 1;
                dir.path().join(format!("w{n}.mcap"))
            },
            |path| {
                let mut w = EpisodeWriter::create(&path, &common::meta(5)).unwrap();
                for s in &steps {
                    w.write_step(s).unwrap();
                }
                w.finish(Some(true)).unwrap();
                std::fs::remove_file(&path).unwrap();
            },
            BatchSize::PerIteration,
        );
    });
    group.finish();
}

fn open_and_index(c: &mut Criterion) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("ep.mcap");
    common::write_episode(&path, 6, 1000, 512);
    c.bench_function("episode_open_1000_frames", |b| {
        b.iter(|| {
            let r = EpisodeReader::open(&path).unwrap();
            assert_eq!(r.n_frames(), 1000);
            r
        });
    });
    let mut group = c.benchmark_group("episode_read");
    group.sample_size(10);
    group.bench_function("decode_all_1000_frames", |b| {
        let r = EpisodeReader::open(&path).unwrap();
        b.iter(|| r.read_steps().unwrap().len());
    });
    group.finish();
}

fn export(c: &mut Criterion) {
    // 1,024 raw points per frame (the simulator gives ~400 per target object, two objects) are
    // FPS-sampled to 512; with 512 raw points FPS is a copy, which isolates the rest.
    for points in [1024usize, 512] {
        export_case(c, points);
    }
}

fn export_case(c: &mut Criterion, points: usize) {
    let root = tempfile::tempdir().unwrap();
    let store = common::export_fixture::store_in(root.path());
    common::export_fixture::queued_store(&store, 30, 100, points);
    drop(store); // checkpoints the WAL into store.sqlite
    let snapshot = root.path().join("data-snapshot");
    copy_dir(&root.path().join("data"), &snapshot);
    let encoder = HashTestEncoder::new(384);
    let mut n = 0u32;
    let mut group = c.benchmark_group("export");
    group.sample_size(10);
    group.measurement_time(Duration::from_secs(20));
    group.bench_function(format!("30_episodes_100_frames_{points}_points"), |b| {
        b.iter_batched(
            || {
                // A fresh copy of the queued store each time (export moves the queue on).
                n += 1;
                let data = root.path().join(format!("data{n}"));
                copy_dir(&snapshot, &data);
                (
                    sadp_sessions::Store::open(&data).unwrap(),
                    root.path().join(format!("out{n}")),
                )
            },
            |(store, out)| {
                let report = export_training_set(&store, &out, &encoder, &mut |_| {}).unwrap();
                assert_eq!(report.manifest.n_frames, 3000);
            },
            BatchSize::PerIteration,
        );
    });
    group.finish();
}

fn copy_dir(from: &std::path::Path, to: &std::path::Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let target = to.join(e.file_name());
        if e.file_type().unwrap().is_dir() {
            copy_dir(&e.path(), &target);
        } else {
            std::fs::copy(e.path(), target).unwrap();
        }
    }
}

criterion_group!(benches, write_frames, open_and_index, export);
criterion_main!(benches);
