//! Simulator budgets (issue 3): one apply (all substeps) ≤ 1 ms median; one observation with a
//! 128×128 RGB-D render + point cloud ≤ 3 ms; a 100-step scripted episode ≤ 0.5 s.
//!
//! `cargo bench -p sadp-sim --bench sim`

#![allow(clippy::unwrap_used)]

use criterion::{Criterion, criterion_group, criterion_main};
use sadp_core::{Action, Pose, TaskId};
use sadp_robot::{Robot, SceneSpec};
use sadp_sim::{SimConfig, SimRobot, gripper_down};

fn action(p: [f64; 3], g: f64) -> Action {
    Action::new(Pose::new(p, gripper_down(0.0)).unwrap(), g).unwrap()
}

/// A 100-step pick-and-place of the rubbish into the bin (waypoints, no planner).
fn episode(sim: &mut SimRobot) -> bool {
    sim.reset(SceneSpec {
        task: TaskId::PutRubbishInBin,
        seed: 1,
    })
    .unwrap();
    let r = sim.object_pose("rubbish").unwrap().position;
    let d = sim.drop_point("bin").unwrap();
    let tcp = sim.tcp_pose().position;
    let legs: [([f64; 3], f64, usize); 6] = [
        ([r[0], r[1], r[2] + 0.1], 1.0, 15),
        (r, 1.0, 10),
        (r, 0.0, 5),
        ([r[0], r[1], 0.25], 0.0, 15),
        ([d[0], d[1], d[2] + 0.1], 0.0, 30),
        ([d[0], d[1], d[2] + 0.1], 1.0, 25),
    ];
    let mut from = tcp;
    for (to, g, n) in legs {
        for k in 1..=n {
            let s = k as f64 / n as f64;
            let p = std::array::from_fn(|i| from[i] + (to[i] - from[i]) * s);
            sim.apply(&action(p, g)).unwrap();
            sim.observe().unwrap();
        }
        from = to;
    }
    sim.task_success()
}

fn benches(c: &mut Criterion) {
    let mut sim = SimRobot::default();
    sim.reset(SceneSpec {
        task: TaskId::PutItemInDrawer,
        seed: 1,
    })
    .unwrap();
    let home = sim.tcp_pose().position;
    let mut k = 0usize;
    c.bench_function("sim_apply_one_action", |b| {
        b.iter(|| {
            k += 1;
            let dy = if k % 20 < 10 { 0.02 } else { -0.02 } * (k % 10) as f64;
            sim.apply(&action([home[0], home[1] + dy, home[2]], 1.0))
                .unwrap()
        })
    });

    let mut cam = SimRobot::new(SimConfig {
        render: true,
        image_size: (128, 128),
        ..SimConfig::default()
    });
    cam.reset(SceneSpec {
        task: TaskId::ToyInBoxClose,
        seed: 1,
    })
    .unwrap();
    c.bench_function("sim_observe_rgbd128_points", |b| {
        b.iter(|| cam.observe().unwrap())
    });

    let mut ep = SimRobot::default();
    assert!(episode(&mut ep), "the benchmark episode succeeds");
    c.bench_function("sim_episode_100_steps", |b| b.iter(|| episode(&mut ep)));
}

criterion_group! {
    name = sim;
    config = Criterion::default().sample_size(20);
    targets = benches
}
criterion_main!(sim);
