//! The calibration poses: the board held in front of the camera at varied positions and tilts,
//! each reachable by the UR5e (analytic IK from the previous pose) and fully in the camera's view.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::{Board, CalibrationError};
use sadp_robot::camera::PinholeCamera;
use sadp_robot::kinematics::{Transform, Ur5eKinematics};

/// Where and how the board is shown to the camera.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PosePlan {
    /// Number of poses.
    pub count: usize,
    /// Centre of the board positions, in the base frame (m).
    pub centre: [f64; 3],
    /// Half ranges of the board position around `centre` along base x, y, z (m).
    pub spread: [f64; 3],
    /// Largest tilt of the board away from facing the camera, about either in-plane axis (deg).
    pub max_tilt_deg: f64,
    /// Largest roll of the board about its normal (deg).
    pub max_roll_deg: f64,
    /// Seed of the pose sampler.
    pub seed: u64,
}

impl Default for PosePlan {
    fn default() -> Self {
        Self {
            count: 14,
            centre: [0.55, 0.0, 0.30],
            spread: [0.06, 0.12, 0.08],
            max_tilt_deg: 30.0,
            max_roll_deg: 40.0,
            seed: 7,
        }
    }
}

/// Least angle between any two planned board orientations (deg): Tsai–Lenz needs rotations
/// about varied axes.
const MIN_ROTATION_GAP_DEG: f64 = 8.0;
/// Largest joint change between consecutive poses (rad): no wrist flips on the way.
const MAX_JOINT_STEP: f64 = 1.6;
/// Lowest height of any link frame above the table (m).
const MIN_LINK_HEIGHT: f64 = 0.03;
/// Margin kept between the plate and the image border (fraction of the image size).
const VIEW_MARGIN: f64 = 0.03;
/// Candidates tried before giving up.
const MAX_CANDIDATES: usize = 5000;

/// Plans `plan.count` TCP targets (base frame). `camera` is the camera, or its nominal placement
/// on the real robot: every pose shows the whole plate to it, face on within the tilt limit.
/// `mount` is the board in the TCP frame; `start` the joints the arm starts from.
pub fn plan_poses(
    kin: &Ur5eKinematics,
    start: [f64; 6],
    camera: &PinholeCamera,
    board: &Board,
    mount: &Transform,
    plan: &PosePlan,
) -> Result<Vec<Transform>, CalibrationError> {
    let mut rng = ChaCha8Rng::seed_from_u64(plan.seed);
    let eye = camera.extrinsics.translation;
    let mut out: Vec<Transform> = Vec::with_capacity(plan.count);
    let mut rotations: Vec<Transform> = Vec::new();
    let mut q = start;
    let mount_inv = mount.inverse();
    for _ in 0..MAX_CANDIDATES {
        if out.len() >= plan.count {
            break;
        }
        let p: [f64; 3] =
            std::array::from_fn(|i| plan.centre[i] + plan.spread[i] * rng.random_range(-1.0..=1.0));
        let tilt = plan.max_tilt_deg.to_radians();
        let (a, b) = (
            rng.random_range(-tilt..=tilt),
            rng.random_range(-tilt..=tilt),
        );
        let roll = plan.max_roll_deg.to_radians();
        let c = rng.random_range(-roll..=roll);
        let board_pose = Transform {
            rotation: facing(eye, p),
            translation: p,
        }
        .mul(&rot(0, a))
        .mul(&rot(1, b))
        .mul(&rot(2, c));
        if !visible(camera, board, &board_pose) {
            continue;
        }
        if rotations.iter().any(|r| {
            super::solve::rotation_angle(r, &board_pose).to_degrees() < MIN_ROTATION_GAP_DEG
        }) {
            continue;
        }
        let tcp = board_pose.mul(&mount_inv);
        let Ok(next) = kin.inverse_nearest(&tcp, &q) else {
            continue;
        };
        let step = next
            .iter()
            .zip(&q)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        let low = kin.link_frames(&next)[1..]
            .iter()
            .any(|f| f.translation[2] < MIN_LINK_HEIGHT);
        if step > MAX_JOINT_STEP || low {
            continue;
        }
        q = next;
        rotations.push(board_pose);
        out.push(tcp);
    }
    if out.len() < plan.count {
        return Err(CalibrationError::Planning(format!(
            "found only {} of {} reachable poses showing the board around {:?} (widen the spread or move the camera)",
            out.len(),
            plan.count,
            plan.centre
        )));
    }
    Ok(out)
}

/// A rotation whose z axis points from `p` at `eye`, x horizontal.
fn facing(eye: [f64; 3], p: [f64; 3]) -> [[f64; 3]; 3] {
    let n = normalise([eye[0] - p[0], eye[1] - p[1], eye[2] - p[2]]);
    let mut x = cross([0.0, 0.0, 1.0], n);
    if dot(x, x) < 1e-9 {
        x = [1.0, 0.0, 0.0];
    }
    let x = normalise(x);
    let y = cross(n, x);
    [[x[0], y[0], n[0]], [x[1], y[1], n[1]], [x[2], y[2], n[2]]]
}

/// Whether the whole plate projects inside the image (with a margin), in front of the camera,
/// with its printed face towards it.
pub fn visible(camera: &PinholeCamera, board: &Board, base_t_board: &Transform) -> bool {
    let k = camera.intrinsics;
    let cam_t_board = camera.extrinsics.inverse().mul(base_t_board);
    let normal = cam_t_board.axis(2);
    if dot(normal, cam_t_board.translation) >= 0.0 {
        return false;
    }
    let (mu, mv) = (VIEW_MARGIN * k.width as f64, VIEW_MARGIN * k.height as f64);
    board.outline().iter().all(|c| {
        let p = cam_t_board.transform_point(*c);
        if p[2] < 0.05 {
            return false;
        }
        let (u, v) = (k.fx * p[0] / p[2] + k.cx, k.fy * p[1] / p[2] + k.cy);
        u > mu && u < k.width as f64 - mu && v > mv && v < k.height as f64 - mv
    })
}

/// Rotation by `angle` about local axis `axis` (0 x, 1 y, 2 z).
fn rot(axis: usize, angle: f64) -> Transform {
    let (s, c) = angle.sin_cos();
    let rotation = match axis {
        0 => [[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]],
        1 => [[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]],
        _ => [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]],
    };
    Transform {
        rotation,
        translation: [0.0; 3],
    }
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn normalise(a: [f64; 3]) -> [f64; 3] {
    let n = dot(a, a).sqrt().max(1e-12);
    a.map(|v| v / n)
}
