//! Acceptance tests on sequences rendered by the simulator's camera (known pose, per-pixel
//! object ids): recording round trip, target selection IoU against the ground-truth object
//! pixels, staleness and dropped frames, a calibration for another serial.

use std::collections::HashSet;
use std::sync::Arc;

use sadp_core::{SteppedClock, TaskId};

use super::*;
use sadp_robot::camera::{Camera, CameraFrame};
use sadp_robot::{Robot, SceneSpec, TargetPointSource};
use sadp_sim::{SimConfig, SimRobot};

fn sim(task: TaskId, seed: u64, size: (u32, u32)) -> SimRobot {
    let mut r = SimRobot::new(SimConfig {
        image_size: size,
        ..SimConfig::default()
    });
    r.reset(SceneSpec { task, seed }).unwrap();
    r
}

/// Records `n` frames of a scene, one per control step (the arm holds still).
fn record(
    task: TaskId,
    seed: u64,
    n: usize,
    size: (u32, u32),
) -> (tempfile::TempDir, std::path::PathBuf, SimRobot) {
    let (dir, path, robot, _) = record_frames(task, seed, n, size);
    (dir, path, robot)
}

fn record_frames(
    task: TaskId,
    seed: u64,
    n: usize,
    size: (u32, u32),
) -> (
    tempfile::TempDir,
    std::path::PathBuf,
    SimRobot,
    Vec<CameraFrame>,
) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("seq.mcap");
    let mut robot = sim(task, seed, size);
    let mut w = SequenceWriter::create(&path, "sim").unwrap();
    let mut frames = Vec::new();
    for _ in 0..n {
        let f = robot.capture().unwrap();
        w.write(&f).unwrap();
        frames.push(f);
        let hold = sadp_core::Action {
            tcp: robot.tcp_pose(),
            gripper: 1.0,
        };
        robot.apply(&hold).unwrap();
    }
    assert_eq!(w.finish().unwrap(), n as u32);
    (dir, path, robot, frames)
}

/// The object id the simulator rendered for `name`: the id most of whose pixels back-project
/// inside the object's bounding box.
fn object_id(robot: &SimRobot, frame: &CameraFrame, name: &str) -> u16 {
    let (lo, hi) = robot.object_aabb(name).unwrap();
    let mut all = PixelCloud::default();
    let everywhere = WorkspaceBox {
        min: [-5.0; 3],
        max: [5.0; 3],
    };
    depth_to_base_points(frame, &frame.extrinsics, &everywhere, 10.0, &mut all);
    let mut counts = std::collections::HashMap::<u16, usize>::new();
    for (p, &px) in all.points.iter().zip(&all.pixels) {
        let inside =
            (0..3).all(|i| f64::from(p[i]) >= lo[i] - 0.002 && f64::from(p[i]) <= hi[i] + 0.002);
        let id = frame.object_ids[px as usize];
        if inside && id >= 3 {
            *counts.entry(id).or_default() += 1;
        }
    }
    counts
        .into_iter()
        .max_by_key(|(_, c)| *c)
        .map(|(id, _)| id)
        .unwrap()
}

/// Ground truth: the pixels of object `id` whose points lie in the workspace.
fn truth(frame: &CameraFrame, id: u16, config: &PerceptionConfig) -> HashSet<u32> {
    let mut c = PixelCloud::default();
    depth_to_base_points(
        frame,
        &frame.extrinsics,
        &config.workspace,
        config.max_depth,
        &mut c,
    );
    c.pixels
        .into_iter()
        .filter(|&p| frame.object_ids[p as usize] == id)
        .collect()
}

fn iou(a: &HashSet<u32>, b: &HashSet<u32>) -> f64 {
    let inter = a.intersection(b).count() as f64;
    let union = (a.len() + b.len()) as f64 - inter;
    inter / union.max(1.0)
}

#[test]
fn recorded_sequence_round_trips_through_mcap() {
    let (_dir, path, _robot, written) = record_frames(TaskId::PutRubbishInBin, 1, 3, (64, 48));
    let seq = read_sequence(&path).unwrap();
    assert_eq!(seq.serial, "sim");
    assert_eq!(seq.frames.len(), 3);
    let live = &written[2];
    let back = &seq.frames[2];
    assert!(
        back.depth == live.depth,
        "depth differs after the round trip"
    );
    assert!(back.rgb == live.rgb, "colour differs after the round trip");
    assert!(
        back.object_ids == live.object_ids,
        "object ids differ after the round trip"
    );
    assert!(
        live.object_ids.iter().any(|&i| i >= 3),
        "the render shows objects"
    );
    assert!((back.t - live.t).abs() < 1e-9);
    let k = (back.intrinsics, live.intrinsics);
    assert!(
        (k.0.fx - k.1.fx).abs() < 1e-9 && (k.0.cx - k.1.cx).abs() < 1e-9,
        "{k:?}"
    );
    for i in 0..3 {
        assert!((back.extrinsics.translation[i] - live.extrinsics.translation[i]).abs() < 1e-9);
        for j in 0..3 {
            assert!((back.extrinsics.rotation[i][j] - live.extrinsics.rotation[i][j]).abs() < 1e-9);
        }
    }
    assert!(seq.frames[0].t < seq.frames[1].t);
}

/// The operator's pick: the listed cluster whose pixel box holds most of `gt`.
fn operator_pick(listing: &[ClusterSummary], gt: &HashSet<u32>, width: u32) -> usize {
    listing
        .iter()
        .max_by_key(|c| {
            let [u0, v0, u1, v1] = c.pixel_box;
            gt.iter()
                .filter(|&&p| {
                    let (u, v) = (p % width, p / width);
                    u >= u0 && u < u1 && v >= v0 && v < v1
                })
                .count()
        })
        .unwrap()
        .index
}

#[test]
fn picked_targets_match_ground_truth_object_pixels() {
    let config = PerceptionConfig::default();
    // Each group is what one cluster shows: objects that touch (a box and its lid) cannot be
    // told apart by geometry, and the policy takes the points of all of them anyway.
    let cases: [(TaskId, u64, &[&[&str]]); 5] = [
        (TaskId::PutRubbishInBin, 0, &[&["rubbish"], &["bin"]]),
        (TaskId::PutRubbishInBin, 7, &[&["rubbish"], &["bin"]]),
        (TaskId::SpongeInPlate, 3, &[&["sponge"], &["plate"]]),
        (TaskId::MeatOffGrill, 1, &[&["meat", "grill"]]),
        (TaskId::ToyInBoxClose, 2, &[&["toy"], &["box", "lid"]]),
    ];
    for (task, seed, groups) in cases {
        let (_dir, path, robot, frames) = record_frames(task, seed, 3, (640, 480));
        let clock = Arc::new(SteppedClock::new(10.0));
        let camera =
            ReplayCamera::open(&path, Playback::PerCapture { looped: false }, clock.clone())
                .unwrap();
        let mut source = CameraTargetPoints::new(
            Box::new(camera),
            CameraPose::FromFrames,
            clock.clone(),
            config,
        )
        .unwrap();
        let handle = source.handle();
        let listing = handle.clusters().unwrap();
        let group_truth = |frame: &CameraFrame, group: &[&str]| -> HashSet<u32> {
            group
                .iter()
                .flat_map(|n| truth(frame, object_id(&robot, frame, n), &config))
                .collect()
        };
        let mut names = Vec::new();
        for group in groups {
            let i = operator_pick(&listing, &group_truth(&frames[0], group), 640);
            for name in *group {
                handle.pick(name, i).unwrap();
                names.push(name.to_string());
            }
        }
        for frame in &frames[1..] {
            clock.advance(0.1);
            let pts = source.target_points(&names).unwrap();
            assert_eq!(pts.len(), 512);
            let view = handle.view().unwrap();
            for group in groups {
                let gt = group_truth(frame, group);
                let sel: HashSet<u32> = view.selected_pixels[group[0]].iter().copied().collect();
                let score = iou(&sel, &gt);
                eprintln!("{task:?} seed {seed} {group:?}: IoU {score:.3}");
                assert!(
                    score >= 0.9,
                    "{task:?} seed {seed} {group:?}: IoU {score:.3} ({} selected, {} truth)",
                    sel.len(),
                    gt.len()
                );
            }
            // Every returned point belongs to a picked cluster.
            let picked: Vec<[f32; 3]> = view
                .selected
                .values()
                .flat_map(|&i| view.cluster_points[i].clone())
                .collect();
            assert!(pts.iter().all(|p| picked.contains(p)));
        }
    }
}

#[test]
fn stale_or_dropped_frames_are_errors_not_old_points() {
    let (_dir, path, _robot) = record(TaskId::PutRubbishInBin, 0, 4, (160, 120));
    // Drop frames 1 and 2: a 0.3 s gap in a 0.1 s-period recording.
    let mut seq = read_sequence(&path).unwrap();
    let period = seq.frames[1].t - seq.frames[0].t;
    seq.frames.drain(1..3);
    let clock = Arc::new(SteppedClock::new(100.0));
    let camera =
        ReplayCamera::from_sequence("gappy".into(), seq, Playback::Realtime, clock.clone())
            .unwrap();
    let config = PerceptionConfig {
        max_age: 1.5 * period,
        clusters: ClusterParams {
            min_points: 5,
            ..ClusterParams::default()
        },
        ..PerceptionConfig::default()
    };
    let mut source = CameraTargetPoints::new(
        Box::new(camera),
        CameraPose::FromFrames,
        clock.clone(),
        config,
    )
    .unwrap();
    let handle = source.handle();
    let rubbish = handle
        .clusters()
        .unwrap()
        .into_iter()
        .min_by(|a, b| a.centroid[1].total_cmp(&b.centroid[1]))
        .unwrap();
    handle.pick("rubbish", rubbish.index).unwrap();
    let objects = ["rubbish".to_string()];
    assert_eq!(source.target_points(&objects).unwrap().len(), 512);
    // Two periods later the newest frame is still frame 0: stale.
    clock.advance(2.0 * period);
    let err = source.target_points(&objects).unwrap_err().to_string();
    assert!(err.contains("stale") && err.contains("old"), "{err}");
    assert!(
        handle.view().is_none(),
        "a failed observation leaves no view to act on"
    );
    // Frame 3 arrives: fresh again.
    clock.advance(1.2 * period);
    assert!(source.target_points(&objects).is_ok());
    // The recording ends: the last frame ages and is refused.
    clock.advance(5.0 * period);
    let err = source.target_points(&objects).unwrap_err().to_string();
    assert!(err.contains("stale"), "{err}");
}

#[test]
fn a_missing_frame_or_an_unpicked_target_is_an_error() {
    let (_dir, path, _robot) = record(TaskId::PutRubbishInBin, 0, 1, (160, 120));
    let clock = Arc::new(SteppedClock::new(0.0));
    let camera =
        ReplayCamera::open(&path, Playback::PerCapture { looped: false }, clock.clone()).unwrap();
    let mut source = CameraTargetPoints::new(
        Box::new(camera),
        CameraPose::FromFrames,
        clock,
        PerceptionConfig {
            clusters: ClusterParams {
                min_points: 5,
                ..ClusterParams::default()
            },
            ..PerceptionConfig::default()
        },
    )
    .unwrap();
    let err = source.target_points(&["bin".to_string()]).unwrap_err();
    let msg = err.to_string();
    assert!(
        matches!(err, sadp_robot::RobotError::Perception(_)),
        "{err:?}"
    );
    assert!(
        msg.contains("pick the cluster showing \"bin\"") && msg.contains("#0 at ("),
        "{msg}"
    );
    let err = source
        .target_points(&["bin".to_string()])
        .unwrap_err()
        .to_string();
    assert!(err.contains("ended"), "{err}");
}

#[test]
fn a_calibration_for_another_camera_is_refused() {
    let (_dir, path, _robot) = record(TaskId::PutRubbishInBin, 0, 1, (32, 24));
    let clock = Arc::new(SteppedClock::new(0.0));
    let camera =
        ReplayCamera::open(&path, Playback::PerCapture { looped: true }, clock.clone()).unwrap();
    let ext = CameraExtrinsic {
        serial: "843112071234".into(),
        base_t_camera: sadp_robot::kinematics::Transform::IDENTITY,
        date: "2026-12-13T07:00:00Z".into(),
        residual_mm: 1.0,
        residual_deg: 0.1,
    };
    let err = CameraTargetPoints::new(
        Box::new(camera),
        CameraPose::Calibrated(ext),
        clock,
        PerceptionConfig::default(),
    )
    .unwrap_err()
    .to_string();
    assert!(
        err.contains("843112071234") && err.contains("sim") && !err.contains('\n'),
        "{err}"
    );
}

#[test]
fn tracker_follows_small_moves_and_reports_a_jump() {
    let cluster = |c: [f32; 3]| Cluster {
        centroid: c,
        min: c,
        max: c,
        members: vec![0],
    };
    let mut t = TargetTracker::new(0.05);
    t.pick("toy", [0.4, 0.0, 0.02]);
    let frame1 = [cluster([0.6, 0.2, 0.02]), cluster([0.42, 0.01, 0.02])];
    assert_eq!(t.follow("toy", &frame1).unwrap(), 1);
    let frame2 = [cluster([0.44, 0.02, 0.05]), cluster([0.6, 0.2, 0.02])];
    assert_eq!(t.follow("toy", &frame2).unwrap(), 0);
    let err = t
        .follow("toy", &[cluster([0.7, 0.3, 0.02])])
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("lost \"toy\"") && err.contains("pick it again"),
        "{err}"
    );
    assert!(t.follow("bin", &frame1).is_err());
}

#[test]
fn ransac_finds_a_tilted_table_and_removes_it() {
    // A plane tilted 5° about y, 1 cm above the base, and a 4 cm box on it.
    let tilt = 5f32.to_radians();
    let mut cloud = PixelCloud::default();
    for i in 0..100 {
        for j in 0..100 {
            let (x, y) = (0.3 + i as f32 * 0.004, -0.2 + j as f32 * 0.004);
            cloud.points.push([x, y, 0.01 + x * tilt.tan()]);
            cloud.pixels.push(cloud.pixels.len() as u32);
        }
    }
    for i in 0..20 {
        for j in 0..20 {
            let (x, y) = (0.5 + i as f32 * 0.002, 0.0 + j as f32 * 0.002);
            cloud.points.push([x, y, 0.05 + x * tilt.tan()]);
            cloud.pixels.push(cloud.pixels.len() as u32);
        }
    }
    let plane = fit_table_plane(&cloud.points, &PlaneFit::default(), 1).unwrap();
    assert!((plane.normal[2] - tilt.cos()).abs() < 1e-3, "{plane:?}");
    assert!(plane.noise < 1e-4, "{plane:?}");
    remove_plane(&mut cloud, &plane, PlaneFit::default().removal_band(&plane));
    assert_eq!(cloud.len(), 400);
    let clusters = cluster_cloud(&cloud, &ClusterParams::default());
    assert_eq!(clusters.len(), 1);
    assert!(
        (clusters[0].centroid[0] - 0.519).abs() < 1e-3,
        "{:?}",
        clusters[0].centroid
    );
}

fn venv_python() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../.venv/bin/python")
}

#[test]
fn realsense_without_a_camera_says_so_in_one_line() {
    let python = venv_python();
    assert!(
        python.exists(),
        "{} missing: run make setup",
        python.display()
    );
    let probe = std::process::Command::new(&python)
        .args([
            "-c",
            "import pyrealsense2 as rs; print(len(rs.context().query_devices()))",
        ])
        .output()
        .unwrap();
    let devices = String::from_utf8_lossy(&probe.stdout).trim().to_string();
    if !devices.is_empty() && devices != "0" {
        eprintln!(
            "{devices} RealSense camera(s) attached: the no-camera path cannot be checked here"
        );
        return;
    }
    let clock = Arc::new(SteppedClock::new(0.0));
    let err = RealSenseCamera::open(
        RealSenseConfig {
            python,
            ..RealSenseConfig::default()
        },
        clock,
    )
    .unwrap_err()
    .to_string();
    if probe.status.success() {
        assert_eq!(
            err,
            "no RealSense camera attached (pyrealsense2 found 0 devices)"
        );
    } else {
        assert!(
            err.contains("pyrealsense2 cannot be imported") && !err.contains('\n'),
            "{err}"
        );
    }
}

#[test]
fn realsense_sidecar_streams_and_is_restarted_when_it_dies() {
    // `--synthetic` runs the real sidecar and protocol with generated frames (no camera here).
    let clock = Arc::new(SteppedClock::new(5.0));
    let config = RealSenseConfig {
        python: venv_python(),
        width: 64,
        height: 48,
        fps: 60,
        extra_args: vec!["--synthetic".into(), "--exit-after".into(), "3".into()],
        frame_timeout: std::time::Duration::from_secs(5),
        max_restarts: 1,
        ..RealSenseConfig::default()
    };
    let mut cam = RealSenseCamera::open(config, clock).unwrap();
    assert_eq!(cam.serial().as_deref(), Some("synthetic"));
    let f = cam.capture().unwrap();
    assert_eq!(
        (f.depth.width, f.depth.height, f.rgb.data.len()),
        (64, 48, 64 * 48 * 3)
    );
    assert!((f.intrinsics.cx - 32.0).abs() < 1e-9, "{:?}", f.intrinsics);
    assert!((f.depth.data[0] - 0.8).abs() < 1e-6, "{}", f.depth.data[0]);
    assert!(
        f.t <= 5.0 && f.t > 4.0,
        "stamped on our clock minus its age: {}",
        f.t
    );
    let mut n = 1;
    let err = loop {
        match cam.capture() {
            Ok(_) => n += 1,
            Err(e) => break e.to_string(),
        }
    };
    assert!(n <= 3, "{n} frames from a sidecar that sends 3");
    assert!(
        err.contains("sidecar died") && err.contains("restarted it (1 of 1)"),
        "{err}"
    );
    assert!(cam.capture().is_ok(), "frames again after the restart");
    let err = loop {
        if let Err(e) = cam.capture() {
            break e.to_string();
        }
    };
    assert!(err.contains("gave up after 1 restarts"), "{err}");
    assert_eq!(cam.restarts(), 1);
}

#[test]
fn a_segmentation_service_picks_what_the_operator_did_not() {
    use std::io::{BufRead, BufReader, Read, Write};
    // A stand-in for an open-vocabulary segmentation service (none can be reached from here):
    // for "rubbish" it answers the cluster with the smallest y (the rubbish is at y < 0).
    let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let port = listener.local_addr().unwrap().port();
    let server = std::thread::spawn(move || {
        let (s, _) = listener.accept().unwrap();
        let mut r = BufReader::new(s.try_clone().unwrap());
        let mut len = 0usize;
        loop {
            let mut line = String::new();
            r.read_line(&mut line).unwrap();
            if let Some(v) = line.to_ascii_lowercase().strip_prefix("content-length:") {
                len = v.trim().parse().unwrap();
            }
            if line == "\r\n" {
                break;
            }
        }
        let mut body = vec![0u8; len];
        r.read_exact(&mut body).unwrap();
        let v: serde_json::Value = serde_json::from_slice(&body).unwrap();
        assert_eq!(v["object"], "rubbish");
        let w = v["width"].as_u64().unwrap() as usize;
        let h = v["height"].as_u64().unwrap() as usize;
        assert_eq!(
            v["image_rgb8_base64"].as_str().unwrap().len(),
            (w * h * 3).div_ceil(3) * 4
        );
        let best = v["clusters"]
            .as_array()
            .unwrap()
            .iter()
            .min_by(|a, b| {
                a["centroid"][1]
                    .as_f64()
                    .unwrap()
                    .total_cmp(&b["centroid"][1].as_f64().unwrap())
            })
            .unwrap()["index"]
            .as_u64()
            .unwrap();
        let reply = format!("{{\"index\": {best}}}");
        let mut s = s;
        write!(
            s,
            "HTTP/1.1 200 OK\r\nContent-Length: {}\r\nConnection: close\r\n\r\n{reply}",
            reply.len()
        )
        .unwrap();
        best as usize
    });
    let (_dir, path, robot) = record(TaskId::PutRubbishInBin, 0, 2, (320, 240));
    let clock = Arc::new(SteppedClock::new(0.0));
    let camera =
        ReplayCamera::open(&path, Playback::PerCapture { looped: true }, clock.clone()).unwrap();
    let segmenter = HttpSegmenter::new(
        &format!("http://127.0.0.1:{port}/segment"),
        std::time::Duration::from_secs(5),
    )
    .unwrap();
    let mut source = CameraTargetPoints::new(
        Box::new(camera),
        CameraPose::FromFrames,
        clock,
        PerceptionConfig::default(),
    )
    .unwrap()
    .with_segmenter(Box::new(segmenter));
    let pts = source.target_points(&["rubbish".to_string()]).unwrap();
    let picked = server.join().unwrap();
    let view = source.handle().view().unwrap();
    assert_eq!(view.selected["rubbish"], picked);
    let at = robot.object_pose("rubbish").unwrap().position;
    assert!(
        pts.iter()
            .all(|p| (0..2).all(|i| (f64::from(p[i]) - at[i]).abs() < 0.03)),
        "points at the rubbish"
    );
    // Picked once: the next observation tracks it without asking the (now gone) service.
    assert!(source.target_points(&["rubbish".to_string()]).is_ok());
}

#[test]
fn the_listing_names_each_picked_object_s_cluster_without_moving_its_track() {
    let (_dir, path, _robot) = record(TaskId::PutRubbishInBin, 0, 3, (320, 240));
    let clock = Arc::new(SteppedClock::new(10.0));
    let camera =
        ReplayCamera::open(&path, Playback::PerCapture { looped: true }, clock.clone()).unwrap();
    let config = PerceptionConfig::default();
    let source =
        CameraTargetPoints::new(Box::new(camera), CameraPose::FromFrames, clock, config).unwrap();
    let handle = source.handle();
    assert!(handle.listing().is_none(), "no frame captured yet");
    let first = handle.list().unwrap();
    assert!(first.clusters.len() >= 2, "{:?}", first.clusters);
    assert!(first.picks.is_empty());
    assert_eq!(
        (first.image_size, first.serial.as_deref()),
        ((320, 240), Some("sim"))
    );
    let picked = handle.pick("bin", 1).unwrap();
    let listing = handle.listing().unwrap();
    assert_eq!(listing.picks.get("bin"), Some(&Some(1)));
    assert_eq!(listing.clusters[1], picked);
    // A fresh frame of the still scene: the bin is found in the same cluster again.
    let again = handle.list().unwrap();
    assert_eq!(again.picks.get("bin"), Some(&Some(1)));

    // `locate` reports where a track is without moving it; a far cluster is a lost target.
    let mut t = TargetTracker::new(0.05);
    t.pick("toy", [0.4, 0.0, 0.02]);
    assert_eq!(
        t.locate("toy", &[[0.9, 0.0, 0.0], [0.41, 0.0, 0.02]])
            .unwrap(),
        1
    );
    assert_eq!(t.locate("toy", &[[0.44, 0.0, 0.02]]).unwrap(), 0);
    assert!(t.locate("toy", &[[0.7, 0.3, 0.02]]).is_err());
    assert_eq!(
        t.locate("toy", &[[0.44, 0.0, 0.02]]).unwrap(),
        0,
        "the track did not move"
    );
}
