//! The calibration target: a printed chessboard on a white plate, its corner geometry (what the
//! detector measures) and its rendering by the simulator's pinhole camera (a textured plane,
//! supersampled so the corner edges are anti-aliased as a real lens blurs them).

// Index loops over parallel RGB channel arrays read clearer here.
#![allow(clippy::needless_range_loop)]

use sadp_robot::camera::{CameraFrame, PinholeCamera};
use sadp_robot::kinematics::Transform;

/// A chessboard plate. Board frame: origin at the plate centre, x along the corner columns, y
/// along the corner rows, z out of the printed face. The corner square beside corner 0
/// (diagonally outside it) is black, which fixes the detector's corner order.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Board {
    /// Inner corners per row (along x).
    pub cols: u32,
    /// Inner corner rows (along y).
    pub rows: u32,
    /// Square side (m).
    pub square: f64,
    /// White border around the squares (m).
    pub margin: f64,
}

impl Default for Board {
    /// 9 × 6 inner corners (10 × 7 squares of 25 mm) with a 20 mm border: 290 × 215 mm.
    fn default() -> Self {
        Self {
            cols: 9,
            rows: 6,
            square: 0.025,
            margin: 0.02,
        }
    }
}

/// Albedo of the printed black and white (as the simulator renders them).
const BLACK: f64 = 20.0;
const WHITE: f64 = 235.0;
/// Colour of the plate's back.
const BACK: [u8; 3] = [110, 100, 90];
/// Supersampling per pixel side.
const SUPERSAMPLE: usize = 4;

impl Board {
    /// Checks the geometry: at least 3 × 3 corners, one count odd and one even (so the pattern is
    /// not symmetric under a half turn), positive finite sizes.
    pub fn validate(&self) -> Result<(), String> {
        if self.cols < 3 || self.rows < 3 {
            return Err(format!(
                "board has {} × {} inner corners; at least 3 × 3 needed",
                self.cols, self.rows
            ));
        }
        if (self.cols + self.rows).is_multiple_of(2) {
            return Err(format!(
                "board {} × {} inner corners: one count must be odd and the other even",
                self.cols, self.rows
            ));
        }
        if !(self.square.is_finite() && self.square > 0.0) {
            return Err(format!("board square = {} m must be positive", self.square));
        }
        if !(self.margin.is_finite() && self.margin >= 0.0) {
            return Err(format!("board margin = {} m must be >= 0", self.margin));
        }
        Ok(())
    }

    /// Position of inner corner 0 (column 0, row 0) in the board frame.
    fn first_corner(&self) -> [f64; 2] {
        [
            -(self.cols as f64 - 1.0) / 2.0 * self.square,
            -(self.rows as f64 - 1.0) / 2.0 * self.square,
        ]
    }

    /// The inner corners in the board frame, row by row (`cols` per row), as the detector orders
    /// them.
    pub fn object_points(&self) -> Vec<[f64; 3]> {
        let [x0, y0] = self.first_corner();
        (0..self.rows)
            .flat_map(|j| {
                (0..self.cols).map(move |i| {
                    [
                        x0 + i as f64 * self.square,
                        y0 + j as f64 * self.square,
                        0.0,
                    ]
                })
            })
            .collect()
    }

    /// Centre of the black corner square diagonally outside corner 0, and of the white square
    /// beside it (the detector's orientation probes).
    pub fn orientation_probes(&self) -> ([f64; 3], [f64; 3]) {
        let [x0, y0] = self.first_corner();
        let h = self.square / 2.0;
        ([x0 - h, y0 - h, 0.0], [x0 + h, y0 - h, 0.0])
    }

    /// Half extents (x, y) of the plate.
    pub fn half_size(&self) -> [f64; 2] {
        [
            (self.cols as f64 + 1.0) * self.square / 2.0 + self.margin,
            (self.rows as f64 + 1.0) * self.square / 2.0 + self.margin,
        ]
    }

    /// The plate's four corners in the board frame.
    pub fn outline(&self) -> [[f64; 3]; 4] {
        let [hx, hy] = self.half_size();
        [
            [-hx, -hy, 0.0],
            [hx, -hy, 0.0],
            [hx, hy, 0.0],
            [-hx, hy, 0.0],
        ]
    }

    /// Printed albedo (0–255) at board-frame `(x, y)`, or `None` off the plate.
    fn albedo(&self, x: f64, y: f64) -> Option<f64> {
        let [hx, hy] = self.half_size();
        if x.abs() > hx || y.abs() > hy {
            return None;
        }
        let [x0, y0] = self.first_corner();
        let a = ((x - x0) / self.square).floor() + 1.0;
        let b = ((y - y0) / self.square).floor() + 1.0;
        let inside = (0.0..=self.cols as f64).contains(&a) && (0.0..=self.rows as f64).contains(&b);
        if !inside {
            return Some(WHITE);
        }
        Some(if (a + b) as i64 % 2 == 0 {
            BLACK
        } else {
            WHITE
        })
    }
}

/// Renders the simulator scene seen by `camera` (the table) with the board plate at
/// `base_t_board`, occluding what lies behind it. The plate takes object id 2 (robot).
pub fn render_board(
    camera: &PinholeCamera,
    board: &Board,
    base_t_board: &Transform,
    t: f64,
) -> CameraFrame {
    let mut frame = camera.render(&[], t);
    let k = camera.intrinsics;
    let w = k.width as usize;
    let cam_t_board = camera.extrinsics.inverse().mul(base_t_board);
    let board_t_cam = cam_t_board.inverse();
    let eye = board_t_cam.translation;
    let (x0, x1, y0, y1) = screen_rect(camera, board, &cam_t_board);
    let light = normalise([0.3, 0.2, 1.0]);
    // A calibration is done in good light: mostly ambient, a little of the scene's key light.
    let shade = 0.8 + 0.2 * dot(base_t_board.axis(2), light).abs();
    let n = SUPERSAMPLE;
    for y in y0..y1 {
        for x in x0..x1 {
            let i = y * w + x;
            let behind = frame.depth.data[i];
            let background = [0, 1, 2].map(|c| frame.rgb.data[i * 3 + c] as f64);
            let mut sum = [0.0f64; 3];
            let mut hits = 0usize;
            let mut depth_sum = 0.0f64;
            for sy in 0..n {
                for sx in 0..n {
                    let u = x as f64 + (sx as f64 + 0.5) / n as f64;
                    let v = y as f64 + (sy as f64 + 0.5) / n as f64;
                    // Ray in the camera frame with unit optical-axis component: the plane
                    // parameter is then the depth.
                    let d = board_t_cam.rotate_vector([(u - k.cx) / k.fx, (v - k.cy) / k.fy, 1.0]);
                    let hit = plate_hit(board, eye, d).filter(|(tt, _)| {
                        behind <= 0.0 || !behind.is_finite() || *tt < f64::from(behind)
                    });
                    match hit {
                        Some((tt, colour)) => {
                            hits += 1;
                            depth_sum += tt;
                            for c in 0..3 {
                                sum[c] += colour[c] * shade;
                            }
                        }
                        None => {
                            for c in 0..3 {
                                sum[c] += background[c];
                            }
                        }
                    }
                }
            }
            if hits == 0 {
                continue;
            }
            let total = (n * n) as f64;
            for c in 0..3 {
                frame.rgb.data[i * 3 + c] = (sum[c] / total).round().clamp(0.0, 255.0) as u8;
            }
            if hits * 2 >= n * n {
                frame.depth.data[i] = (depth_sum / hits as f64) as f32;
                frame.object_ids[i] = 2;
            }
        }
    }
    frame
}

/// The plate hit by a board-frame ray from `eye` along `d`: plane parameter and colour.
fn plate_hit(board: &Board, eye: [f64; 3], d: [f64; 3]) -> Option<(f64, [f64; 3])> {
    if d[2].abs() < 1e-12 {
        return None;
    }
    let tt = -eye[2] / d[2];
    if tt <= 0.0 {
        return None;
    }
    let albedo = board.albedo(eye[0] + tt * d[0], eye[1] + tt * d[1])?;
    // Seen from behind (the eye on the −z side): the plate's plain back.
    let colour = if eye[2] > 0.0 {
        [albedo; 3]
    } else {
        BACK.map(f64::from)
    };
    Some((tt, colour))
}

/// Pixel rectangle covering the plate (the whole image if the plate crosses the camera plane).
fn screen_rect(
    camera: &PinholeCamera,
    board: &Board,
    cam_t_board: &Transform,
) -> (usize, usize, usize, usize) {
    let k = camera.intrinsics;
    let (w, h) = (k.width as usize, k.height as usize);
    let (mut u0, mut u1, mut v0, mut v1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for corner in board.outline() {
        let p = cam_t_board.transform_point(corner);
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
        clampi(u0.floor() - 1.0, w),
        clampi(u1.ceil() + 1.0, w),
        clampi(v0.floor() - 1.0, h),
        clampi(v1.ceil() + 1.0, h),
    )
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn normalise(a: [f64; 3]) -> [f64; 3] {
    let n = dot(a, a).sqrt().max(1e-12);
    a.map(|v| v / n)
}
