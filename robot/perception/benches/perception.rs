//! Perception budget (issue 11): one 640×480 depth frame → 512 sampled target points ≤ 50 ms on
//! this machine (the paper's perception step takes about 250 ms).
//!
//! The simulated camera in the loop (`SADP_SIM_POINTS=camera`): one observation's render of the
//! cell's D435 at 640×480 with its depth model, and render + the whole pipeline → 512 points.
//!
//! `cargo bench -p sadp-perception --bench perception`

#![allow(clippy::unwrap_used)]

use std::sync::Arc;

use criterion::{Criterion, criterion_group, criterion_main};
use sadp_core::{SteppedClock, TaskId};
use sadp_perception::{
    CameraPose, CameraTargetPoints, PerceptionConfig, Playback, RecordedSequence, ReplayCamera,
    segment_frame, simulated_camera_points,
};
use sadp_robot::TargetPointSource;
use sadp_robot::camera::Camera;
use sadp_robot::{Robot, SceneSpec};
use sadp_sim::{SimCameraConfig, SimConfig, SimRobot};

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

fn sim_camera(c: &mut Criterion) {
    let mut sim = SimRobot::new(SimConfig::default());
    let mut camera = sim.cell_camera(SimCameraConfig::d435(true));
    let scene = SceneSpec {
        task: TaskId::PutRubbishInBin,
        seed: 0,
    };
    sim.reset(scene).unwrap();
    c.bench_function("sim D435 640x480: render + depth model", |b| {
        b.iter(|| camera.capture().unwrap())
    });
    let base_t_camera = camera.config().camera.extrinsics;
    let ids = camera.clone();
    let clock = camera.clock();
    let source = simulated_camera_points(
        Box::new(camera),
        base_t_camera,
        clock,
        Box::new(move |n| ids.object_id(n)),
    )
    .unwrap();
    let mut sim = sim.with_target_points(Box::new(source));
    sim.reset(scene).unwrap();
    let objects = ["rubbish".to_string(), "bin".to_string()];
    sim.set_target_objects(&objects).unwrap();
    c.bench_function(
        "sim D435 640x480: observe = render + depth model + pipeline -> 512 points",
        |b| {
            b.iter(|| {
                let obs = sim.observe().unwrap();
                assert_eq!(obs.target_points.len(), 512);
                obs
            })
        },
    );
}

criterion_group!(benches, bench, sim_camera);
criterion_main!(benches);
