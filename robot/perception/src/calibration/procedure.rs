//! The guided procedure: move the arm through the planned poses, let it settle, take an image at
//! each, detect the board in all of them (one sidecar call) and pair the detections with the
//! robot's measured TCP poses. The camera is the real one or the simulator's rendering the board.

use sadp_core::Action;

use super::sidecar::{GrayImage, Sidecar, to_gray};
use super::solve::{Sample, distance, rotation_angle};
use super::{Board, CalibrationError};
use sadp_robot::Robot;
use sadp_robot::camera::{Camera, CameraFrame, Intrinsics, PinholeCamera};
use sadp_robot::kinematics::Transform;

/// A camera that shows the calibration board. `base_t_gripper` is where the robot measured its
/// TCP when the image is taken (a real camera ignores it; the simulator draws the board there).
pub trait BoardCamera {
    /// The camera's serial number (names the calibration file).
    fn serial(&self) -> String;
    /// Takes one image.
    fn capture(
        &mut self,
        base_t_gripper: &Transform,
        t: f64,
    ) -> Result<CameraFrame, CalibrationError>;
}

/// The simulator camera looking at the board held at the TCP.
#[derive(Debug, Clone, PartialEq)]
pub struct SimBoardCamera {
    /// The camera (its extrinsics are the ground truth the calibration should recover).
    pub camera: PinholeCamera,
    /// The board.
    pub board: Board,
    /// The board in the TCP frame.
    pub mount: Transform,
}

/// The serial the simulator camera reports.
pub const SIM_SERIAL: &str = "sim";

impl SimBoardCamera {
    /// A D435-like 1280 × 720 camera at the simulator's default scene placement, with the
    /// default board on [`default_mount`].
    pub fn scene_default() -> Self {
        let camera = PinholeCamera::scene_default(1280, 720);
        Self {
            camera,
            board: Board::default(),
            mount: default_mount(),
        }
    }
}

/// The board in the TCP frame: 15 mm in front of the fingertips, its face along the TCP z axis,
/// turned a quarter about it and a little off-centre (as a plate clamped in the fingers is).
pub fn default_mount() -> Transform {
    Transform {
        rotation: [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]],
        translation: [0.01, -0.02, 0.015],
    }
}

impl BoardCamera for SimBoardCamera {
    fn serial(&self) -> String {
        SIM_SERIAL.to_owned()
    }

    fn capture(
        &mut self,
        base_t_gripper: &Transform,
        t: f64,
    ) -> Result<CameraFrame, CalibrationError> {
        let pose = base_t_gripper.mul(&self.mount);
        Ok(super::board::render_board(
            &self.camera,
            &self.board,
            &pose,
            t,
        ))
    }
}

/// A real camera (any [`Camera`]) with its serial.
pub struct LiveBoardCamera<C: Camera> {
    /// The camera.
    pub camera: C,
    /// Its serial number.
    pub serial: String,
}

impl<C: Camera> BoardCamera for LiveBoardCamera<C> {
    fn serial(&self) -> String {
        self.serial.clone()
    }

    fn capture(
        &mut self,
        _base_t_gripper: &Transform,
        _t: f64,
    ) -> Result<CameraFrame, CalibrationError> {
        self.camera
            .capture()
            .map_err(|e| CalibrationError::Camera(e.to_string()))
    }
}

/// How the arm is moved to each pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MoveSettings {
    /// The pose counts as reached within this distance (m) …
    pub tolerance_m: f64,
    /// … and this angle (deg), with the TCP still between two control steps.
    pub tolerance_deg: f64,
    /// Control steps allowed per pose.
    pub max_steps: usize,
}

impl Default for MoveSettings {
    fn default() -> Self {
        Self {
            tolerance_m: 1e-3,
            tolerance_deg: 0.1,
            max_steps: 400,
        }
    }
}

/// Progress of [`collect`], for a progress bar or a prompt.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum Progress {
    /// The arm is about to move to pose `index` (of `total`).
    Moving { index: usize, total: usize },
    /// The arm reached pose `index` (of `total`) and the image is about to be taken.
    AtPose { index: usize, total: usize },
}

/// The images and robot poses of a run, before detection.
#[derive(Debug, Clone, PartialEq)]
pub struct Capture {
    /// The camera's intrinsics (from the first frame).
    pub intrinsics: Intrinsics,
    /// Measured TCP pose at each image.
    pub base_t_gripper: Vec<Transform>,
    /// The images, greyscale.
    pub images: Vec<GrayImage>,
}

/// Moves through `poses` (TCP targets in the base frame), captures one image at each, calls
/// `on_progress` at each pose (an `Err` from it aborts the run, e.g. the operator declined).
pub fn capture(
    robot: &mut dyn Robot,
    camera: &mut dyn BoardCamera,
    poses: &[Transform],
    settings: &MoveSettings,
    on_progress: &mut dyn FnMut(Progress) -> Result<(), CalibrationError>,
) -> Result<Capture, CalibrationError> {
    let mut grippers = Vec::with_capacity(poses.len());
    let mut images = Vec::with_capacity(poses.len());
    let mut intrinsics = None;
    for (index, target) in poses.iter().enumerate() {
        on_progress(Progress::Moving {
            index,
            total: poses.len(),
        })?;
        let (reached, t) = move_to(robot, target, settings)?;
        on_progress(Progress::AtPose {
            index,
            total: poses.len(),
        })?;
        let frame = camera.capture(&reached, t)?;
        intrinsics.get_or_insert(frame.intrinsics);
        grippers.push(reached);
        images.push(to_gray(&frame.rgb));
    }
    let intrinsics =
        intrinsics.ok_or_else(|| CalibrationError::Planning("no poses to visit".into()))?;
    Ok(Capture {
        intrinsics,
        base_t_gripper: grippers,
        images,
    })
}

/// Detects the board in every captured image and pairs the results with the robot poses.
pub fn detect(
    sidecar: &Sidecar,
    board: &Board,
    capture: &Capture,
    max_reprojection_px: f64,
) -> Result<Vec<Sample>, CalibrationError> {
    let detections = sidecar.detect(
        board,
        &capture.intrinsics,
        max_reprojection_px,
        &capture.images,
    )?;
    Ok(capture
        .base_t_gripper
        .iter()
        .zip(detections)
        .map(|(g, detection)| Sample {
            base_t_gripper: *g,
            detection,
        })
        .collect())
}

/// The TCP counts as still when it moves less than this between two control steps (m, rad): above
/// a real arm's encoder noise, far below the calibration's tolerance.
const STILL_M: f64 = 5e-5;
const STILL_RAD: f64 = 1e-4;

/// Applies the target until the measured TCP is within tolerance and still; returns the
/// measured TCP pose and the robot's time.
fn move_to(
    robot: &mut dyn Robot,
    target: &Transform,
    settings: &MoveSettings,
) -> Result<(Transform, f64), CalibrationError> {
    let robot_err = |e: sadp_robot::RobotError| CalibrationError::Robot(e.to_string());
    let action = Action {
        tcp: target.to_pose(),
        gripper: 0.0,
    };
    let mut last: Option<Transform> = None;
    for _ in 0..settings.max_steps.max(1) {
        robot.apply(&action).map_err(robot_err)?;
        let obs = robot.observe().map_err(robot_err)?;
        let tcp = Transform::from_pose(&obs.proprio.tcp);
        let close = distance(tcp.translation, target.translation) < settings.tolerance_m
            && rotation_angle(&tcp, target).to_degrees() < settings.tolerance_deg;
        let still = last.is_some_and(|l| {
            distance(l.translation, tcp.translation) < STILL_M
                && rotation_angle(&l, &tcp) < STILL_RAD
        });
        if close && still {
            return Ok((tcp, obs.t));
        }
        last = Some(tcp);
    }
    Err(CalibrationError::Robot(format!(
        "the arm did not reach calibration pose {:?} within {} control steps",
        target.translation, settings.max_steps
    )))
}
