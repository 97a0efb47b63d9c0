//! Perception budget (issue 11): one 640×480 depth frame → 512 sampled target points ≤ 50 ms on
//! this machine (the paper's perception step takes about 250 ms).
//!
//! `cargo bench -p sadp-perception --bench perception`

#![allow(clippy::unwrap_used)]

use std::sync::Arc;

use criterion::{Criterion, criterion_group, criterion_main};
use sadp_core::{SteppedClock, TaskId};
use sadp_perception::{
    CameraPose, CameraTargetPoints, PerceptionConfig, Playback, RecordedSequence, ReplayCamera,
    segment_frame,
};
use sadp_robot::TargetPointSource;
use sadp_robot::camera::Camera;
use sadp_robot::{Robot, SceneSpec};
use sadp_sim::{SimConfig, SimRobot};

fn bench(c: &mut Criterion) {
    let mut sim = SimRobot::new(SimConfig {
        image_size: (640, 480),
        ..SimConfig::default()
    });
    sim.reset(SceneSpec {
        task: TaskId::PutRubbishInBin,
        seed: 0,
    })
    .unwrap();
    let frame = sim.capture().unwrap();
    let config = PerceptionConfig::default();

    c.bench_function("segment 640x480 (crop, RANSAC table, clusters)", |b| {
        b.iter(|| segment_frame(&frame, &frame.extrinsics, &config))
    });

    let clock = Arc::new(SteppedClock::new(0.0));
    let seq = RecordedSequence {
        serial: "sim".into(),
        frames: vec![frame.clone()],
    };
    let camera = ReplayCamera::from_sequence(
        "bench".into(),
        seq,
        Playback::PerCapture { looped: true },
        clock.clone(),
    )
    .unwrap();
    let mut source =
        CameraTargetPoints::new(Box::new(camera), CameraPose::FromFrames, clock, config).unwrap();
    let handle = source.handle();
    let rubbish = handle
        .clusters()
        .unwrap()
        .into_iter()
        .min_by(|a, b| a.centroid[1].total_cmp(&b.centroid[1]))
        .unwrap();
    handle.pick("rubbish", rubbish.index).unwrap();
    let bin = handle
        .clusters()
        .unwrap()
        .into_iter()
        .filter(|c| c.centroid[1] > 0.05)
        .max_by_key(|c| c.points)
        .unwrap();
    handle.pick("bin", bin.index).unwrap();
    let objects = ["rubbish".to_string(), "bin".to_string()];
    c.bench_function("depth 640x480 -> 512 target points (rubbish + bin)", |b| {
        b.iter(|| {
            let p = source.target_points(&objects).unwrap();
            assert_eq!(p.len(), 512);
            p
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
