//! The nine scenes (paper §IV-A1), each randomised from the seed (ChaCha8). World frame = robot
//! base frame (standard DH frame 0), z up, table top at z = 0, the work area in front at +x.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sadp_core::TaskId;

use super::layout::{DRAWER_TRAVEL, add, cabinet, container, cuboid, cylinder, lidded_box};
use super::object::ObjectKind;
use super::world::World;

fn r(rng: &mut ChaCha8Rng, lo: f64, hi: f64) -> f64 {
    lo + (hi - lo) * rng.random::<f64>()
}

/// Populates `w` with the scene of `task` for `seed`.
pub(crate) fn build(w: &mut World, task: TaskId, seed: u64) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ ((task.index() as u64) << 56));
    let red = [200, 40, 40];
    let green = [40, 170, 60];
    match task {
        TaskId::PutRubbishInBin => {
            let (x, y) = (r(&mut rng, 0.38, 0.5), r(&mut rng, -0.25, -0.08));
            add(
                w,
                "rubbish",
                ObjectKind::Free,
                [x, y, 0.02],
                vec![cuboid([0.0; 3], [0.02; 3], [120, 120, 110])],
            );
            let (bx, by) = (r(&mut rng, 0.4, 0.52), r(&mut rng, 0.1, 0.25));
            add(
                w,
                "bin",
                ObjectKind::Static,
                [bx, by, 0.0],
                container(0.08, 0.08, 0.1, [60, 60, 70]),
            );
        }
        TaskId::SlideBlockToTarget => {
            let (x, y) = (r(&mut rng, 0.4, 0.52), r(&mut rng, -0.22, -0.1));
            add(
                w,
                "block",
                ObjectKind::Free,
                [x, y, 0.025],
                vec![cuboid([0.0; 3], [0.025; 3], red)],
            );
            let d = r(&mut rng, 0.16, 0.22);
            add(
                w,
                "target",
                ObjectKind::Marker,
                [x, y + d, 0.0005],
                vec![cuboid([0.0; 3], [0.05, 0.05, 0.0005], green)],
            );
        }
        TaskId::MeatOffGrill => {
            let (gx, gy) = (r(&mut rng, 0.45, 0.52), r(&mut rng, -0.05, 0.1));
            add(
                w,
                "grill",
                ObjectKind::Static,
                [gx, gy, 0.04],
                vec![cuboid([0.0; 3], [0.1, 0.1, 0.04], [40, 40, 40])],
            );
            let (mx, my) = (gx + r(&mut rng, -0.04, 0.04), gy + r(&mut rng, -0.04, 0.04));
            add(
                w,
                "meat",
                ObjectKind::Free,
                [mx, my, 0.0925],
                vec![cuboid([0.0; 3], [0.04, 0.025, 0.0125], [150, 60, 50])],
            );
        }
        TaskId::OpenDrawer
        | TaskId::CloseDrawer
        | TaskId::PutItemInDrawer
        | TaskId::ToyInDrawerClose => {
            let open = matches!(task, TaskId::CloseDrawer | TaskId::ToyInDrawerClose);
            let (x, y) = (r(&mut rng, 0.62, 0.68), r(&mut rng, -0.1, 0.1));
            cabinet(w, x, y, if open { DRAWER_TRAVEL } else { 0.0 });
            let side = if y > 0.0 { -1.0 } else { 1.0 };
            let (ix, iy) = (r(&mut rng, 0.36, 0.46), y + side * r(&mut rng, 0.22, 0.3));
            match task {
                TaskId::PutItemInDrawer => {
                    add(
                        w,
                        "item",
                        ObjectKind::Free,
                        [ix, iy, 0.02],
                        vec![cuboid([0.0; 3], [0.02; 3], [220, 180, 30])],
                    );
                }
                TaskId::ToyInDrawerClose => {
                    add(
                        w,
                        "toy",
                        ObjectKind::Free,
                        [ix, iy, 0.02],
                        vec![cuboid([0.0; 3], [0.02; 3], [230, 90, 170])],
                    );
                }
                _ => {}
            }
        }
        TaskId::SpongeInPlate => {
            let (x, y) = (r(&mut rng, 0.38, 0.5), r(&mut rng, -0.25, -0.08));
            add(
                w,
                "sponge",
                ObjectKind::Free,
                [x, y, 0.015],
                vec![cuboid([0.0; 3], [0.045, 0.03, 0.015], [240, 220, 60])],
            );
            let (px, py) = (r(&mut rng, 0.4, 0.52), r(&mut rng, 0.08, 0.22));
            add(
                w,
                "plate",
                ObjectKind::Static,
                [px, py, 0.0075],
                vec![cylinder([0.0; 3], 0.09, 0.0075, [235, 235, 235])],
            );
        }
        TaskId::ToyInBoxClose => {
            let (x, y) = (r(&mut rng, 0.38, 0.48), r(&mut rng, -0.25, -0.1));
            add(
                w,
                "toy",
                ObjectKind::Free,
                [x, y, 0.02],
                vec![cuboid([0.0; 3], [0.02; 3], [230, 90, 170])],
            );
            let (bx, by) = (r(&mut rng, 0.42, 0.5), r(&mut rng, 0.08, 0.2));
            lidded_box(w, bx, by);
        }
    }
    w.refresh_poses();
}
