//! Depth image → points in the robot base frame, cropped to the workspace box. Each point keeps
//! the index of the pixel it came from (for the operator view and for scoring against ground
//! truth).

use sadp_robot::camera::CameraFrame;
use sadp_robot::kinematics::Transform;

/// An axis-aligned box in the robot base frame (metres).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WorkspaceBox {
    pub min: [f64; 3],
    pub max: [f64; 3],
}

impl WorkspaceBox {
    /// The paper's tabletop workspace, about 90 × 50 cm in front of the robot (y across, x away
    /// from the base), from 3 cm under the table to 40 cm above it.
    pub const PAPER: WorkspaceBox = WorkspaceBox {
        min: [0.2, -0.45, -0.03],
        max: [0.75, 0.45, 0.4],
    };

    /// Whether `p` lies inside.
    pub fn contains(&self, p: [f32; 3]) -> bool {
        (0..3).all(|i| f64::from(p[i]) >= self.min[i] && f64::from(p[i]) <= self.max[i])
    }
}

/// Points in the base frame with the pixel index each came from.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PixelCloud {
    pub points: Vec<[f32; 3]>,
    pub pixels: Vec<u32>,
}

impl PixelCloud {
    /// Number of points.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// Whether there are no points.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }
}

/// Back-projects every pixel with a depth in `(0, max_depth]` metres through the frame's
/// intrinsics (pixel centres at `u + 0.5`), maps it by `base_t_camera` and keeps those inside
/// `workspace`.
pub fn depth_to_base_points(
    frame: &CameraFrame,
    base_t_camera: &Transform,
    workspace: &WorkspaceBox,
    max_depth: f32,
    out: &mut PixelCloud,
) {
    out.points.clear();
    out.pixels.clear();
    let k = frame.intrinsics;
    let (w, h) = (k.width as usize, k.height as usize);
    if frame.depth.data.len() < w * h || k.fx <= 0.0 || k.fy <= 0.0 {
        return;
    }
    let r = base_t_camera.rotation.map(|row| row.map(|v| v as f32));
    let t = base_t_camera.translation.map(|v| v as f32);
    let (fx, fy) = (1.0 / k.fx as f32, 1.0 / k.fy as f32);
    let (cx, cy) = (k.cx as f32, k.cy as f32);
    let lo = workspace.min.map(|v| v as f32);
    let hi = workspace.max.map(|v| v as f32);
    let xs: Vec<f32> = (0..w).map(|u| (u as f32 + 0.5 - cx) * fx).collect();
    for v in 0..h {
        let y = (v as f32 + 0.5 - cy) * fy;
        let row = &frame.depth.data[v * w..(v + 1) * w];
        // Per-row constant part of R · (x z, y z, z) = z · (R·(x, y, 1)).
        let by = [
            r[0][1] * y + r[0][2],
            r[1][1] * y + r[1][2],
            r[2][1] * y + r[2][2],
        ];
        for (u, &z) in row.iter().enumerate() {
            if !(z > 0.0 && z <= max_depth) {
                continue;
            }
            let x = xs[u];
            let p = [
                z * (r[0][0] * x + by[0]) + t[0],
                z * (r[1][0] * x + by[1]) + t[1],
                z * (r[2][0] * x + by[2]) + t[2],
            ];
            if p[0] >= lo[0]
                && p[0] <= hi[0]
                && p[1] >= lo[1]
                && p[1] <= hi[1]
                && p[2] >= lo[2]
                && p[2] <= hi[2]
            {
                out.points.push(p);
                out.pixels.push((v * w + u) as u32);
            }
        }
    }
}
