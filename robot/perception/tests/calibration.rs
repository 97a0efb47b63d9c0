//! Eye-to-hand calibration against the simulator: its camera renders the board held at the TCP
//! of the simulated UR5e through planned poses, the OpenCV sidecar (the workspace .venv's Python,
//! `make setup`) detects it and solves Tsai–Lenz, and the result must recover the camera's known
//! pose. Also: refusals (board hidden, noisy detections), a file from another camera serial, and
//! a sidecar whose Python or OpenCV is missing.

// Test helpers outside #[test] functions unwrap too: a failure there is a failed test.
#![allow(clippy::unwrap_used)]

use std::path::PathBuf;
use std::sync::OnceLock;

use sadp_perception::CameraExtrinsic;
use sadp_perception::calibration::{
    BoardCamera, CalibrationError, CalibrationSettings, Capture, Detection, MoveSettings, PosePlan,
    Progress, Sample, Sidecar, SimBoardCamera, capture, detect, distance, plan_poses,
    rotation_angle, solve,
};
use sadp_robot::camera::{CameraFrame, Intrinsics, PinholeCamera};
use sadp_robot::kinematics::{Transform, Ur5eKinematics};
use sadp_sim::{SimConfig, SimRobot};

fn python() -> PathBuf {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../.venv/bin/python");
    assert!(
        p.is_file(),
        "{} missing: run `make setup` (the calibration sidecar needs the venv's OpenCV)",
        p.display()
    );
    p
}

/// A camera placed off the default spot (off-axis, higher), so nothing default can match it.
fn camera() -> SimBoardCamera {
    SimBoardCamera {
        camera: PinholeCamera::looking_at(
            Intrinsics::d435_like(1280, 720),
            [1.12, 0.28, 0.72],
            [0.5, 0.02, 0.22],
        ),
        ..SimBoardCamera::scene_default()
    }
}

fn sim() -> SimRobot {
    SimRobot::new(SimConfig::default())
}

/// The poses, planned against the true camera (the simulator knows it).
fn poses(cam: &SimBoardCamera, robot: &SimRobot, count: usize) -> Vec<Transform> {
    let kin = Ur5eKinematics::new().with_tool(Transform::from_translation([
        0.0,
        0.0,
        SimConfig::default().tool_length,
    ]));
    let plan = PosePlan {
        count,
        ..PosePlan::default()
    };
    plan_poses(
        &kin,
        robot.joints(),
        &cam.camera,
        &cam.board,
        &cam.mount,
        &plan,
    )
    .unwrap()
}

/// One simulated run (14 poses), shared by the tests that only read it.
fn shared_capture() -> &'static Capture {
    static CAPTURE: OnceLock<Capture> = OnceLock::new();
    CAPTURE.get_or_init(|| {
        let mut cam = camera();
        let mut robot = sim();
        let poses = poses(&cam, &robot, 14);
        let mut visited = 0;
        let got = capture(
            &mut robot,
            &mut cam,
            &poses,
            &MoveSettings::default(),
            &mut |p| {
                if matches!(p, Progress::AtPose { .. }) {
                    visited += 1;
                }
                Ok(())
            },
        )
        .unwrap();
        assert_eq!(visited, 14);
        got
    })
}

fn shared_samples() -> Vec<Sample> {
    detect(
        &Sidecar::new(python()),
        &camera().board,
        shared_capture(),
        CalibrationSettings::default().max_reprojection_px,
    )
    .unwrap()
}

#[test]
fn calibration_recovers_the_sim_camera_pose_within_2mm_and_0_2deg() {
    let cam = camera();
    let samples = shared_samples();
    let found = samples
        .iter()
        .filter(|s| matches!(s.detection, Detection::Found { .. }))
        .count();
    assert_eq!(found, 14, "every planned pose shows the whole board");
    let calib = solve(
        &Sidecar::new(python()),
        &samples,
        &CalibrationSettings::default(),
    )
    .unwrap();
    let truth = cam.camera.extrinsics;
    let mm = distance(calib.base_t_camera.translation, truth.translation) * 1000.0;
    let deg = rotation_angle(&calib.base_t_camera, &truth).to_degrees();
    eprintln!(
        "recovered base_T_camera: {mm:.3} mm, {deg:.4}° from the truth; residual {:.3} mm / {:.4}°",
        calib.residual_mm, calib.residual_deg
    );
    assert!(mm < 2.0, "camera position off by {mm:.3} mm");
    assert!(deg < 0.2, "camera rotation off by {deg:.4}°");
    // The board-in-gripper estimate matches the mount, and the table lists every pose.
    let mount_mm = distance(calib.gripper_t_board.translation, cam.mount.translation) * 1000.0;
    assert!(mount_mm < 3.0, "board mount off by {mount_mm:.3} mm");
    assert_eq!(calib.poses.len(), 14);
    assert_eq!(calib.total, 14);
    assert!(
        calib
            .poses
            .iter()
            .all(|p| p.mm.is_finite() && p.reprojection_px < 1.0)
    );
}

/// The simulator camera with the board out of view (the arm's pose reported as elsewhere) at the
/// poses in `hidden`.
struct Hiding {
    inner: SimBoardCamera,
    hidden: Vec<usize>,
    n: usize,
}

impl BoardCamera for Hiding {
    fn serial(&self) -> String {
        self.inner.serial()
    }
    fn capture(&mut self, g: &Transform, t: f64) -> Result<CameraFrame, CalibrationError> {
        let i = self.n;
        self.n += 1;
        if self.hidden.contains(&i) {
            let away = Transform::from_translation([0.0, 0.0, -5.0]).mul(g);
            return self.inner.capture(&away, t);
        }
        self.inner.capture(g, t)
    }
}

#[test]
fn board_hidden_in_too_many_poses_is_refused_naming_the_count() {
    let mut robot = sim();
    let inner = camera();
    let poses = poses(&inner, &robot, 10);
    let mut cam = Hiding {
        inner,
        hidden: vec![0, 2, 3, 5, 7, 9],
        n: 0,
    };
    let got = capture(
        &mut robot,
        &mut cam,
        &poses,
        &MoveSettings::default(),
        &mut |_| Ok(()),
    )
    .unwrap();
    let sidecar = Sidecar::new(python());
    let samples = detect(&sidecar, &cam.inner.board, &got, 1.0).unwrap();
    for (i, s) in samples.iter().enumerate() {
        let found = matches!(s.detection, Detection::Found { .. });
        assert_eq!(
            found,
            !cam.hidden.contains(&i),
            "pose {i}: {:?}",
            s.detection
        );
    }
    let err = solve(&sidecar, &samples, &CalibrationSettings::default()).unwrap_err();
    let msg = err.to_string();
    assert!(
        matches!(
            err,
            CalibrationError::TooFewPoses {
                detected: 4,
                total: 10,
                min: 8
            }
        ),
        "{msg}"
    );
    assert!(
        msg.contains("only 4 of 10 poses") && msg.contains("at least 8"),
        "{msg}"
    );
    assert!(!msg.contains('\n'));
}

#[test]
fn noisy_detections_are_refused_naming_the_residual() {
    let mut samples = shared_samples();
    // Board poses jittered by up to ±12 mm and ±1.5° (a shaky mount or bad corners).
    for (i, s) in samples.iter_mut().enumerate() {
        if let Detection::Found { camera_t_board, .. } = &mut s.detection {
            let k = i as f64;
            let j = |a: f64| (k * a).sin();
            let wobble = Transform::from_position_quaternion(
                [0.012 * j(1.7), 0.012 * j(2.3), 0.012 * j(3.1)],
                [0.013 * j(0.9), 0.013 * j(1.3), 0.013 * j(2.9), 1.0],
            );
            *camera_t_board = camera_t_board.mul(&wobble);
        }
    }
    let err = solve(
        &Sidecar::new(python()),
        &samples,
        &CalibrationSettings::default(),
    )
    .unwrap_err();
    let msg = err.to_string();
    let CalibrationError::ResidualTooLarge { mm, deg, .. } = err else {
        panic!("expected a residual refusal, got {msg}");
    };
    assert!(mm > 5.0 || deg > 1.0, "{msg}");
    assert!(msg.contains(&format!("residual {mm:.2} mm")), "{msg}");
    assert!(
        msg.contains("exceeds the limit 5 mm / 1°") && !msg.contains('\n'),
        "{msg}"
    );
}

#[test]
fn a_calibration_file_from_another_camera_serial_is_refused() {
    let samples = shared_samples();
    let calib = solve(
        &Sidecar::new(python()),
        &samples,
        &CalibrationSettings::default(),
    )
    .unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("sim.json");
    calib
        .extrinsic(&camera().serial(), "2026-12-13T08:00:00Z")
        .save(&path)
        .unwrap();
    let back = CameraExtrinsic::load_for(&path, "sim").unwrap();
    assert_eq!(back.base_t_camera, calib.base_t_camera);
    assert!((back.residual_mm - calib.residual_mm).abs() < 1e-12);
    let err = CameraExtrinsic::load_for(&path, "841512070231")
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("\"sim\"") || (err.contains("sim") && err.contains("841512070231")),
        "{err}"
    );
    assert!(err.contains("841512070231") && !err.contains('\n'), "{err}");
}

#[test]
fn sidecar_failures_name_what_is_missing() {
    let pair = vec![Transform::IDENTITY; 3];
    // No interpreter at all.
    let err = Sidecar::new("/nonexistent/venv/bin/python")
        .solve_tsai(&pair, &pair)
        .unwrap_err();
    let msg = err.to_string();
    assert!(
        msg.contains("python interpreter /nonexistent/venv/bin/python not found")
            && !msg.contains('\n'),
        "{msg}"
    );
    // An interpreter whose cv2 cannot be imported (a stand-in package shadows OpenCV).
    let dir = tempfile::tempdir().unwrap();
    std::fs::create_dir(dir.path().join("cv2")).unwrap();
    std::fs::write(
        dir.path().join("cv2/__init__.py"),
        "raise ImportError(\"No module named 'cv2'\")\n",
    )
    .unwrap();
    let wrapper = dir.path().join("python");
    std::fs::write(
        &wrapper,
        format!(
            "#!/bin/sh\nPYTHONPATH={} exec {} \"$@\"\n",
            dir.path().display(),
            python().display()
        ),
    )
    .unwrap();
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(&wrapper, std::fs::Permissions::from_mode(0o755)).unwrap();
    let msg = Sidecar::new(&wrapper)
        .solve_tsai(&pair, &pair)
        .unwrap_err()
        .to_string();
    assert!(
        msg.contains("python module cv2 missing")
            && msg.contains("opencv-python-headless")
            && !msg.contains('\n'),
        "{msg}"
    );
    // An interpreter without the venv's site-packages: numpy is missing.
    let bare = dir.path().join("bare-python");
    std::fs::write(
        &bare,
        format!("#!/bin/sh\nexec {} -S \"$@\"\n", python().display()),
    )
    .unwrap();
    std::fs::set_permissions(&bare, std::fs::Permissions::from_mode(0o755)).unwrap();
    let msg = Sidecar::new(&bare)
        .solve_tsai(&pair, &pair)
        .unwrap_err()
        .to_string();
    assert!(msg.contains("python module numpy missing"), "{msg}");
}
