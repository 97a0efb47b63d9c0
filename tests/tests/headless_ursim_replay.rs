//! A replayed camera sequence drives a headless rollout against the real `sadp-ursim` binary end
//! to end: the simulator's camera records the `put_rubbish_in_bin` table (known pose, object ids),
//! `sadp-tui --robot ur5e` runs with `SADP_UR_POINTS=replay:FILE`, the operator's picks in
//! `SADP_UR_PICK` (the rubbish) and in the script (`pick bin N`, on the Perception screen), and
//! every recorded frame's target points are points of the picked clusters of the replay (not
//! the emulator's embedded scene); the picks are recorded in the episode. Processes are killed by a guard, pass or fail.

use std::collections::HashSet;
use std::process::Command;
use std::sync::Arc;

use sadp_core::{SystemClock, TaskId};
use sadp_e2e::ursim::Emulator;
use sadp_e2e::{Workspace, assert_ok, sadp_tui, workspace_root};
use sadp_perception::{
    CameraPose, CameraTargetPoints, PerceptionConfig, Playback, ReplayCamera, read_sequence,
    record_sequence, segment_frame,
};
use sadp_robot::{Robot, SceneSpec};
use sadp_sessions::EpisodeReader;
use sadp_sim::{SimConfig, SimRobot};

fn key(p: [f32; 3]) -> [u32; 3] {
    p.map(f32::to_bits)
}

#[test]
fn replayed_sequence_drives_a_headless_rollout_on_ursim() {
    let ws = Workspace::new();
    let seq = ws.dir.path().join("table.mcap");
    let scene = SceneSpec {
        task: TaskId::PutRubbishInBin,
        seed: 0,
    };
    let mut sim = SimRobot::new(SimConfig {
        image_size: (320, 240),
        ..SimConfig::default()
    });
    sim.reset(scene).expect("reset the simulator");
    record_sequence(&seq, "sim", &mut sim, 4).expect("record the sequence");

    // The operator's picks: the listed clusters nearest the rubbish and the bin.
    let clock = Arc::new(SystemClock::new());
    let camera = ReplayCamera::open(&seq, Playback::PerCapture { looped: true }, clock.clone())
        .expect("open the sequence");
    let config = PerceptionConfig::default();
    let source = CameraTargetPoints::new(Box::new(camera), CameraPose::FromFrames, clock, config)
        .expect("source");
    let listing = source.handle().clusters().expect("clusters");
    let nearest = |name: &str| {
        let p = sim.object_pose(name).expect("object").position;
        let d = |c: [f32; 3]| {
            (0..3)
                .map(|i| (f64::from(c[i]) - p[i]).powi(2))
                .sum::<f64>()
        };
        listing
            .iter()
            .min_by(|a, b| d(a.centroid).total_cmp(&d(b.centroid)))
            .expect("a cluster")
            .index
    };
    let (rubbish, bin) = (nearest("rubbish"), nearest("bin"));
    assert_ne!(rubbish, bin, "{listing:?}");

    // Every point the picked clusters of the replay hold.
    let mut allowed = HashSet::new();
    for f in read_sequence(&seq).expect("read").frames {
        let seg = segment_frame(&f, &f.extrinsics, &config);
        for i in [rubbish, bin] {
            allowed.extend(seg.cluster_points(i).into_iter().map(key));
        }
    }

    let emu = Emulator::start(30_000);
    let script = ws.dir.path().join("replay.script");
    std::fs::write(
        &script,
        format!(
            "set_task \"put the rubbish in the bin\"\nplan\nscreen perception\npick bin {bin}\n\
             snapshot perception\nplan_accept\nstep 6\nsave_episode\nquit\n"
        ),
    )
    .expect("write script");
    let mut cmd = Command::new(sadp_tui());
    cmd.arg("--store")
        .arg(ws.data())
        .args(["--headless", "--script"])
        .arg(&script)
        .arg("--snapshots")
        .arg(ws.snapshots())
        .args(["--robot", "ur5e", "--no-policy"])
        .current_dir(workspace_root());
    // The emulator's ports and lateness threshold; the target points from the replay instead.
    let out = emu
        .with_env(cmd)
        .env("SADP_UR_POINTS", format!("replay:{}", seq.display()))
        .env("SADP_UR_PICK", format!("rubbish={rubbish}"))
        .output()
        .expect("run sadp-tui");
    assert_ok(&out);

    // The Perception screen lists the replay's clusters with both picks.
    let pane = std::fs::read_to_string(ws.snapshots().join("perception.txt")).expect("snapshot");
    assert!(pane.contains("camera: serial sim"), "{pane}");
    assert!(
        pane.contains(&format!("rubbish = #{rubbish}")) && pane.contains(&format!("bin = #{bin}")),
        "{pane}"
    );

    let files = ws.episode_files();
    assert_eq!(files.len(), 1, "{files:?}");
    let reader = EpisodeReader::open(&files[0]).expect("episode");
    assert_eq!(reader.meta().robot_kind, "ur5e");
    let contents = reader.read().expect("steps and events");
    let events: Vec<&str> = contents.events.iter().map(|e| e.text.as_str()).collect();
    for (object, index) in [("rubbish", rubbish), ("bin", bin)] {
        let line = format!("target {object:?}: cluster #{index} at (");
        assert!(
            events.iter().any(|e| e.starts_with(&line)),
            "{line} in {events:?}"
        );
    }
    let steps = contents.steps;
    assert_eq!(steps.len(), 6);
    let rubbish_at = sim.object_pose("rubbish").expect("rubbish").position;
    for s in &steps {
        assert_eq!(s.target_points.len(), 512, "step {}", s.frame.step);
        let foreign = s
            .target_points
            .iter()
            .filter(|p| !allowed.contains(&key(**p)))
            .count();
        assert_eq!(
            foreign, 0,
            "step {}: points not from the replay's picked clusters",
            s.frame.step
        );
        // Both objects are in the cloud: some points near the rubbish, some far from it.
        let near = s
            .target_points
            .iter()
            .filter(|p| (0..2).all(|i| (f64::from(p[i]) - rubbish_at[i]).abs() < 0.04))
            .count();
        assert!(
            near > 20 && near < 500,
            "step {}: {near} points at the rubbish",
            s.frame.step
        );
    }
}
