//! RGB-D cameras: the [`Camera`] trait (a RealSense adapter implements it on the real robot) and
//! the simulator's D435-like pinhole camera, rendered by analytic ray casting.

use sadp_core::{DepthImage, RgbImage};

use crate::kinematics::Transform;
use crate::shape::Shape;

/// Pinhole intrinsics (pixels).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Intrinsics {
    pub width: u32,
    pub height: u32,
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
}

impl Intrinsics {
    /// A D435-like colour camera (69° horizontal field of view) at `width × height`.
    pub fn d435_like(width: u32, height: u32) -> Self {
        let fx = (width as f64 / 2.0) / (69.0_f64.to_radians() / 2.0).tan();
        Self {
            width,
            height,
            fx,
            fy: fx,
            cx: width as f64 / 2.0,
            cy: height as f64 / 2.0,
        }
    }
}

/// One aligned RGB-D capture.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraFrame {
    pub rgb: RgbImage,
    /// Depth along the optical axis (m); 0 where nothing was hit.
    pub depth: DepthImage,
    /// Per-pixel object id: 0 background, 1 table, 2 robot, 3 + i the scene's i-th object.
    pub object_ids: Vec<u16>,
    pub intrinsics: Intrinsics,
    /// Camera pose in the world frame (optical frame: z forward, x right, y down).
    pub extrinsics: Transform,
    /// Capture time (s).
    pub t: f64,
}

/// A source of aligned RGB-D frames.
pub trait Camera: Send {
    /// Captures one frame.
    fn capture(&mut self) -> Result<CameraFrame, crate::RobotError>;

    /// The camera's serial number, when it has one (calibration files are tied to it).
    fn serial(&self) -> Option<String> {
        None
    }
}

/// Where the simulated cell's camera stands ([`PinholeCamera::eye_to_hand_cell`]), base frame (m).
pub const CELL_CAMERA_EYE: [f64; 3] = [1.05, 0.25, 0.62];
/// The point the cell's camera looks at, base frame (m).
pub const CELL_CAMERA_TARGET: [f64; 3] = [0.47, 0.0, 0.05];
/// The cell camera's roll about its optical axis (degrees).
pub const CELL_CAMERA_ROLL_DEG: f64 = 1.5;

/// Something the ray caster can hit.
#[derive(Debug, Clone, Copy)]
pub struct RenderItem {
    pub pose: Transform,
    pub inverse: Transform,
    pub shape: Shape,
    pub colour: [u8; 3],
    pub id: u16,
}

/// The simulated camera's optics and placement.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PinholeCamera {
    pub intrinsics: Intrinsics,
    pub extrinsics: Transform,
}

impl PinholeCamera {
    /// Looks from `eye` at `target` with world z up.
    pub fn looking_at(intrinsics: Intrinsics, eye: [f64; 3], target: [f64; 3]) -> Self {
        let f = normalise(sub(target, eye));
        let right = normalise(cross(f, [0.0, 0.0, 1.0]));
        let down = cross(f, right);
        let rotation = [
            [right[0], down[0], f[0]],
            [right[1], down[1], f[1]],
            [right[2], down[2], f[2]],
        ];
        Self {
            intrinsics,
            extrinsics: Transform {
                rotation,
                translation: eye,
            },
        }
    }

    /// The default scene camera: in front of the table, facing the robot.
    pub fn scene_default(width: u32, height: u32) -> Self {
        Self::looking_at(
            Intrinsics::d435_like(width, height),
            [1.15, 0.0, 0.65],
            [0.45, 0.0, 0.05],
        )
    }

    /// The simulated cell's eye-to-hand camera, as a calibration would give it: a D435 on a
    /// tripod in front of the table and to the robot's left — at (1.05, 0.25, 0.62) m in the base
    /// frame, looking at (0.47, 0, 0.05) m (the middle of the paper's workspace), rolled 1.5°
    /// about its optical axis (a tripod head is never quite level). The whole workspace
    /// (`sadp_perception::WorkspaceBox::PAPER`) is in view at 640 × 480, 0.6–1.2 m away.
    pub fn eye_to_hand_cell(width: u32, height: u32) -> Self {
        let mut cam = Self::looking_at(
            Intrinsics::d435_like(width, height),
            CELL_CAMERA_EYE,
            CELL_CAMERA_TARGET,
        );
        let (s, c) = CELL_CAMERA_ROLL_DEG.to_radians().sin_cos();
        // R · Rz(roll): the optical frame turned about its own z (forward) axis.
        for row in &mut cam.extrinsics.rotation {
            let (x, y) = (row[0], row[1]);
            row[0] = c * x + s * y;
            row[1] = -s * x + c * y;
        }
        cam
    }

    /// Renders `items` and the table (z = 0 plane, id 1) into an aligned RGB-D frame.
    pub fn render(&self, items: &[RenderItem], t: f64) -> CameraFrame {
        let k = self.intrinsics;
        let (w, h) = (k.width as usize, k.height as usize);
        let mut depth = vec![0.0f32; w * h];
        let mut ids = vec![0u16; w * h];
        let mut rgb = vec![0u8; w * h * 3];
        let mut best_t = vec![f64::INFINITY; w * h];
        let mut normal = vec![[0.0f64; 3]; w * h];
        let mut colour = vec![[0u8; 3]; w * h];
        let eye = self.extrinsics.translation;
        let rays: Vec<[f64; 3]> = (0..w * h)
            .map(|i| {
                let (u, v) = ((i % w) as f64 + 0.5, (i / w) as f64 + 0.5);
                self.extrinsics
                    .rotate_vector([(u - k.cx) / k.fx, (v - k.cy) / k.fy, 1.0])
            })
            .collect();
        // Table plane.
        for (i, d) in rays.iter().enumerate() {
            if d[2] < -1e-9 {
                let tt = -eye[2] / d[2];
                let p = [eye[0] + tt * d[0], eye[1] + tt * d[1]];
                if p[0] > -0.4 && p[0] < 1.2 && p[1].abs() < 0.8 {
                    best_t[i] = tt;
                    ids[i] = 1;
                    normal[i] = [0.0, 0.0, 1.0];
                    colour[i] = [180, 170, 150];
                }
            }
        }
        let inv_cam = self.extrinsics.inverse();
        for item in items {
            let (x0, x1, y0, y1) = self.screen_rect(item, &inv_cam);
            let o = item.inverse.transform_point(eye);
            for y in y0..y1 {
                for x in x0..x1 {
                    let i = y * w + x;
                    let d = item.inverse.rotate_vector(rays[i]);
                    if let Some((tt, n)) = item.shape.ray_hit(o, d, best_t[i]) {
                        best_t[i] = tt;
                        ids[i] = item.id;
                        normal[i] = item.pose.rotate_vector(n);
                        colour[i] = item.colour;
                    }
                }
            }
        }
        let light = normalise([0.3, 0.2, 1.0]);
        let f_axis = self.extrinsics.axis(2);
        for i in 0..w * h {
            if ids[i] == 0 {
                rgb[i * 3..i * 3 + 3].copy_from_slice(&[30, 30, 36]);
                continue;
            }
            let d = rays[i];
            depth[i] = (best_t[i] * dot(d, f_axis)) as f32;
            let shade = 0.35 + 0.65 * dot(normal[i], light).abs();
            for c in 0..3 {
                rgb[i * 3 + c] = (colour[i][c] as f64 * shade).clamp(0.0, 255.0) as u8;
            }
        }
        CameraFrame {
            rgb: RgbImage {
                width: k.width,
                height: k.height,
                data: rgb,
            },
            depth: DepthImage {
                width: k.width,
                height: k.height,
                data: depth,
            },
            object_ids: ids,
            intrinsics: k,
            extrinsics: self.extrinsics,
            t,
        }
    }

    /// Pixel rectangle covering the item's bounding box (the full image if it crosses the
    /// camera plane).
    fn screen_rect(&self, item: &RenderItem, inv_cam: &Transform) -> (usize, usize, usize, usize) {
        let k = self.intrinsics;
        let (w, h) = (k.width as usize, k.height as usize);
        let he = item.shape.half_extents();
        let (mut u0, mut u1, mut v0, mut v1) = (
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        );
        for c in 0..8 {
            let l = [
                if c & 1 == 0 { -he[0] } else { he[0] },
                if c & 2 == 0 { -he[1] } else { he[1] },
                if c & 4 == 0 { -he[2] } else { he[2] },
            ];
            let p = inv_cam.transform_point(item.pose.transform_point(l));
            if p[2] < 0.01 {
                return (0, w, 0, h);
            }
            let (u, v) = (k.fx * p[0] / p[2] + k.cx, k.fy * p[1] / p[2] + k.cy);
            u0 = u0.min(u);
            u1 = u1.max(u);
            v0 = v0.min(v);
            v1 = v1.max(v);
        }
        let clampi = |v: f64, hi: usize| v.clamp(0.0, hi as f64) as usize;
        (
            clampi(u0.floor(), w),
            clampi(u1.ceil() + 1.0, w),
            clampi(v0.floor(), h),
            clampi(v1.ceil() + 1.0, h),
        )
    }
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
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
