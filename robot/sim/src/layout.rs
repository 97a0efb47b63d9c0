//! Building blocks of the scenes: parts, point samples, and the reusable fixtures (bin, box with
//! hinged lid, cabinet with drawer).

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::object::{Fixture, Joint, ObjectKind, Part};
use super::world::World;
use sadp_robot::kinematics::Transform;
use sadp_robot::shape::Shape;

/// Surface samples per object (the policy FPS-samples 512 from the union).
pub(crate) const SAMPLES_PER_OBJECT: usize = 400;

pub(crate) fn cuboid(at: [f64; 3], half: [f64; 3], colour: [u8; 3]) -> Part {
    Part {
        local: Transform::from_translation(at),
        shape: Shape::Cuboid { half },
        colour,
    }
}

pub(crate) fn cylinder(at: [f64; 3], radius: f64, half_height: f64, colour: [u8; 3]) -> Part {
    Part {
        local: Transform::from_translation(at),
        shape: Shape::Cylinder {
            radius,
            half_height,
        },
        colour,
    }
}

/// Area-weighted surface samples of `parts` in the object frame, seeded by the object's name so
/// they do not depend on the scene seed.
pub(crate) fn samples(name: &str, parts: &[Part]) -> Vec<[f64; 3]> {
    let seed = name.bytes().fold(0xcbf2_9ce4_8422_2325_u64, |h, b| {
        (h ^ b as u64).wrapping_mul(0x100_0000_01b3)
    });
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let total: f64 = parts.iter().map(|p| p.shape.area()).sum::<f64>().max(1e-12);
    let mut out = Vec::with_capacity(SAMPLES_PER_OBJECT);
    for p in parts {
        let n = ((p.shape.area() / total) * SAMPLES_PER_OBJECT as f64).round() as usize;
        for _ in 0..n.max(1) {
            out.push(p.local.transform_point(p.shape.sample_surface(&mut rng)));
        }
    }
    out
}

pub(crate) fn add(
    w: &mut World,
    name: &'static str,
    kind: ObjectKind,
    at: [f64; 3],
    parts: Vec<Part>,
) -> usize {
    let s = samples(name, &parts);
    w.add_object(name, kind, Transform::from_translation(at), parts, s)
}

/// An open-topped container (5 walls) with outer half extents `hx, hy`, height `h`, walls 1 cm.
pub(crate) fn container(hx: f64, hy: f64, h: f64, colour: [u8; 3]) -> Vec<Part> {
    let t = 0.005;
    vec![
        cuboid([0.0, 0.0, t], [hx, hy, t], colour),
        cuboid([hx - t, 0.0, h / 2.0], [t, hy, h / 2.0], colour),
        cuboid([-hx + t, 0.0, h / 2.0], [t, hy, h / 2.0], colour),
        cuboid([0.0, hy - t, h / 2.0], [hx - 2.0 * t, t, h / 2.0], colour),
        cuboid([0.0, -hy + t, h / 2.0], [hx - 2.0 * t, t, h / 2.0], colour),
    ]
}

/// Cabinet geometry (cabinet frame at its footprint centre on the table).
pub(crate) const CAB_HALF: [f64; 3] = [0.12, 0.14, 0.08];
/// Drawer travel (m).
pub(crate) const DRAWER_TRAVEL: f64 = 0.18;
/// Interior of the drawer in the drawer frame: (min, max).
pub(crate) const DRAWER_INTERIOR: ([f64; 3], [f64; 3]) =
    ([-0.105, -0.115, 0.02], [0.105, 0.115, 0.12]);

/// A cabinet at `(x, y)` (front facing −x, towards the robot) with a drawer opened `opening`
/// metres and a handle bar sticking out of its front. Returns (drawer, handle, fixture index).
pub(crate) fn cabinet(w: &mut World, x: f64, y: f64, opening: f64) -> (usize, usize, usize) {
    let wood = [150, 110, 70];
    let [hx, hy, hz] = CAB_HALF;
    let t = 0.005;
    let cab = vec![
        cuboid([0.0, 0.0, 2.0 * hz - t], [hx, hy, t], wood),
        cuboid([hx - t, 0.0, hz], [t, hy, hz], wood),
        cuboid([0.0, hy - t, hz], [hx - t, t, hz], wood),
        cuboid([0.0, -hy + t, hz], [hx - t, t, hz], wood),
    ];
    add(w, "cabinet", ObjectKind::Static, [x, y, 0.0], cab);
    let light = [200, 170, 120];
    let drawer_parts = vec![
        cuboid([0.0, 0.0, 0.015], [0.11, 0.12, t], light),
        cuboid([0.11 - t, 0.0, 0.07], [t, 0.12, 0.05], light),
        cuboid([0.0, 0.12 - t, 0.07], [0.11, t, 0.05], light),
        cuboid([0.0, -0.12 + t, 0.07], [0.11, t, 0.05], light),
        cuboid([-0.115, 0.0, 0.075], [t, 0.13, 0.065], light),
    ];
    let drawer_closed = Transform::from_translation([x, y, 0.0]);
    let handle_closed = Transform::from_translation([x - 0.15, y, 0.10]);
    let d = add(w, "drawer", ObjectKind::Fixture, [x, y, 0.0], drawer_parts);
    let handle_parts = vec![cuboid([0.0; 3], [0.03, 0.01, 0.01], [60, 60, 60])];
    let h = add(
        w,
        "handle",
        ObjectKind::Fixture,
        [x - 0.15, y, 0.10],
        handle_parts,
    );
    w.fixtures.push(Fixture {
        joint: Joint::Prismatic {
            axis: [-1.0, 0.0, 0.0],
        },
        moving: vec![(d, drawer_closed), (h, handle_closed)],
        q: opening,
        q_min: 0.0,
        q_max: DRAWER_TRAVEL,
        falls_below: None,
    });
    let fi = w.fixtures.len() - 1;
    place_fixture(w, fi);
    (d, h, fi)
}

/// Box outer half extents (x, y) and height.
pub(crate) const BOX_HALF: [f64; 3] = [0.08, 0.08, 0.08];
/// Lid open angle (leaning back past vertical) and the balance angle below which it falls shut.
pub(crate) const LID_OPEN: f64 = 1.75;

/// A box at `(x, y)` with its lid hinged at the back (+x) top edge, open. Returns (box, lid).
pub(crate) fn lidded_box(w: &mut World, x: f64, y: f64) -> (usize, usize) {
    let [hx, hy, h] = BOX_HALF;
    let b = add(
        w,
        "box",
        ObjectKind::Static,
        [x, y, 0.0],
        container(hx, hy, h, [70, 120, 200]),
    );
    let lid_closed = Transform::from_translation([x, y, h + 0.005]);
    let lid_parts = vec![cuboid([0.0; 3], [hx, hy, 0.005], [90, 150, 230])];
    let l = add(w, "lid", ObjectKind::Fixture, [x, y, h + 0.005], lid_parts);
    w.fixtures.push(Fixture {
        joint: Joint::Revolute {
            pivot: [x + hx, y, h + 0.005],
            axis: [0.0, 1.0, 0.0],
        },
        moving: vec![(l, lid_closed)],
        q: LID_OPEN,
        q_min: 0.0,
        q_max: LID_OPEN,
        falls_below: Some(std::f64::consts::FRAC_PI_2 - 0.05),
    });
    let fi = w.fixtures.len() - 1;
    place_fixture(w, fi);
    (b, l)
}

/// Teleports a fixture's moving bodies to its current joint coordinate.
fn place_fixture(w: &mut World, fi: usize) {
    let f = w.fixtures[fi].clone();
    for (oi, closed) in &f.moving {
        let pose = f.pose_at(closed, f.q);
        w.objects[*oi].pose = pose;
        if let Some(h) = w.objects[*oi].body
            && let Some(b) = w.physics.bodies.get_mut(h)
        {
            b.set_position(super::world::to_iso(&pose), true);
        }
    }
}
