//! Success predicates of the nine tasks and completion predicates of the plan primitives.

use sadp_core::{Primitive, Subgoal, TaskId};

use super::layout::DRAWER_INTERIOR;
use super::world::World;

/// Drawer counts as open at or above this fraction of its travel, closed at or below the other.
pub const DRAWER_OPEN_FRACTION: f64 = 0.8;
pub const DRAWER_CLOSED_FRACTION: f64 = 0.05;
/// Lid counts as closed below this angle (rad).
pub const LID_CLOSED_ANGLE: f64 = 0.1;
/// Height (m) above the table a lifted object's bottom must reach.
pub const LIFT_HEIGHT: f64 = 0.08;

pub(crate) fn index(w: &World, name: &str) -> Option<usize> {
    w.objects.iter().position(|o| o.name == name)
}

fn held(w: &World) -> Option<&'static str> {
    w.grasp.map(|g| w.objects[g.object].name)
}

/// Opening fraction of the fixture moving `name` (drawer / handle / lid).
pub(crate) fn fixture_fraction(w: &World, name: &str) -> Option<f64> {
    let i = index(w, name)?;
    w.fixtures
        .iter()
        .find(|f| f.moving.iter().any(|(o, _)| *o == i))
        .map(|f| f.fraction())
}

fn lid_angle(w: &World) -> Option<f64> {
    let i = index(w, "lid")?;
    w.fixtures
        .iter()
        .find(|f| f.moving.iter().any(|(o, _)| *o == i))
        .map(|f| f.q)
}

fn centre(w: &World, name: &str) -> Option<[f64; 3]> {
    index(w, name).map(|i| w.objects[i].pose.translation)
}

fn inside_box(p: [f64; 3], lo: [f64; 3], hi: [f64; 3]) -> bool {
    (0..3).all(|i| p[i] >= lo[i] && p[i] <= hi[i])
}

/// Object `obj` resting inside the drawer's interior, let go.
fn in_drawer(w: &World, obj: &str) -> bool {
    let (Some(p), Some(d)) = (centre(w, obj), index(w, "drawer")) else {
        return false;
    };
    let local = w.objects[d].pose.inverse().transform_point(p);
    held(w) != Some(obj) && inside_box(local, DRAWER_INTERIOR.0, DRAWER_INTERIOR.1)
}

/// Object `obj` inside container `container` (below its rim), let go.
fn in_container(w: &World, obj: &str, container: &str) -> bool {
    let (Some(p), Some(c)) = (centre(w, obj), index(w, container)) else {
        return false;
    };
    let (lo, hi) = w.objects[c].aabb();
    held(w) != Some(obj)
        && p[0] > lo[0] + 0.01
        && p[0] < hi[0] - 0.01
        && p[1] > lo[1] + 0.01
        && p[1] < hi[1] - 0.01
        && p[2] < hi[2]
}

/// Whether the task of the scene is achieved now.
pub(crate) fn task_success(w: &World, task: TaskId) -> bool {
    let drawer = fixture_fraction(w, "drawer").unwrap_or(0.0);
    match task {
        TaskId::PutRubbishInBin => in_container(w, "rubbish", "bin"),
        TaskId::SlideBlockToTarget => match (centre(w, "block"), centre(w, "target")) {
            (Some(b), Some(t)) => {
                (b[0] - t[0]).abs() < 0.05 && (b[1] - t[1]).abs() < 0.05 && b[2] < 0.04
            }
            _ => false,
        },
        TaskId::MeatOffGrill => match (centre(w, "meat"), index(w, "grill")) {
            (Some(m), Some(g)) => {
                let (lo, hi) = w.objects[g].aabb();
                let over = m[0] > lo[0] - 0.02
                    && m[0] < hi[0] + 0.02
                    && m[1] > lo[1] - 0.02
                    && m[1] < hi[1] + 0.02;
                held(w) != Some("meat") && !over && m[2] < 0.04
            }
            _ => false,
        },
        TaskId::OpenDrawer => drawer >= DRAWER_OPEN_FRACTION,
        TaskId::CloseDrawer => drawer <= DRAWER_CLOSED_FRACTION,
        TaskId::PutItemInDrawer => in_drawer(w, "item"),
        TaskId::SpongeInPlate => match (centre(w, "sponge"), centre(w, "plate")) {
            (Some(s), Some(p)) => {
                held(w) != Some("sponge") && (s[0] - p[0]).hypot(s[1] - p[1]) < 0.07 && s[2] < 0.045
            }
            _ => false,
        },
        TaskId::ToyInBoxClose => {
            in_container(w, "toy", "box") && lid_angle(w).is_some_and(|a| a < LID_CLOSED_ANGLE)
        }
        TaskId::ToyInDrawerClose => in_drawer(w, "toy") && drawer <= DRAWER_CLOSED_FRACTION,
    }
}

fn aabb_distance(w: &World, name: &str, p: [f64; 3]) -> Option<f64> {
    let (lo, hi) = w.objects[index(w, name)?].aabb();
    let d: f64 = (0..3)
        .map(|i| (lo[i] - p[i]).max(0.0).max(p[i] - hi[i]))
        .map(|v| v * v)
        .sum();
    Some(d.sqrt())
}

/// Whether the subgoal's primitive is complete on its target now.
pub(crate) fn primitive_complete(w: &World, sg: &Subgoal) -> bool {
    let target = sg.target.as_str();
    let tcp = w.tcp().translation;
    let holding = held(w);
    let held_is = |n: &str| holding == Some(n) || (n == "drawer" && holding == Some("handle"));
    match sg.primitive {
        Primitive::Approach => {
            holding.is_none() && aabb_distance(w, target, tcp).is_some_and(|d| d < 0.06)
        }
        Primitive::Grasp => held_is(target),
        Primitive::Lift => {
            let Some(i) = index(w, target) else {
                return false;
            };
            held_is(target) && w.objects[i].aabb().0[2] > LIFT_HEIGHT
        }
        Primitive::MoveAbove | Primitive::Place => {
            let (Some(g), Some(t)) = (w.grasp, index(w, target)) else {
                return false;
            };
            let p = w.objects[g.object].pose.translation;
            let (lo, hi) = if target == "drawer" {
                drawer_opening_aabb(w).unwrap_or(w.objects[t].aabb())
            } else {
                w.objects[t].aabb()
            };
            let over = p[0] > lo[0] && p[0] < hi[0] && p[1] > lo[1] && p[1] < hi[1];
            let bottom = w.objects[g.object].aabb().0[2];
            if sg.primitive == Primitive::MoveAbove {
                over && bottom > hi[2]
            } else {
                over && bottom > hi[2] - 0.03 && bottom < hi[2] + 0.02
            }
        }
        Primitive::Release => holding.is_none() && w.opening > 0.5,
        Primitive::Push => match target {
            "drawer" => fixture_fraction(w, "drawer").is_some_and(|f| f <= DRAWER_CLOSED_FRACTION),
            _ => task_success(w, TaskId::SlideBlockToTarget),
        },
        Primitive::Pull => {
            fixture_fraction(w, target).is_some_and(|f| f >= DRAWER_OPEN_FRACTION)
                && held_is(target)
        }
        Primitive::Retreat => {
            aabb_distance(w, target, tcp).is_some_and(|d| d > 0.1)
                && holding.is_none_or(|h| h != target)
        }
        Primitive::Close => match target {
            "lid" | "box" => lid_angle(w).is_some_and(|a| a < LID_CLOSED_ANGLE),
            _ => fixture_fraction(w, target).is_some_and(|f| f <= DRAWER_CLOSED_FRACTION),
        },
    }
}

/// World AABB of the drawer's exposed interior (outside the cabinet), if any is exposed.
pub(crate) fn drawer_opening_aabb(w: &World) -> Option<([f64; 3], [f64; 3])> {
    let d = index(w, "drawer")?;
    let cab = index(w, "cabinet")?;
    let front = w.objects[cab].aabb().0[0];
    let pose = w.objects[d].pose;
    let lo = pose.transform_point(DRAWER_INTERIOR.0);
    let hi = pose.transform_point(DRAWER_INTERIOR.1);
    let hi_x = hi[0].min(front);
    (hi_x > lo[0] + 0.02).then_some(([lo[0], lo[1], lo[2]], [hi_x, hi[1], hi[2]]))
}
