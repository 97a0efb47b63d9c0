//! The heuristic motion planner of each primitive: a few Cartesian waypoints computed from the
//! privileged object poses when the subgoal starts, with small seeded randomisation.

use sadp_core::{Plan, Primitive, Subgoal};

use super::scene::DemoScene;

/// A waypoint: TCP position (metres, world frame) and gripper command (1 open, 0 closed).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Waypoint {
    pub(crate) position: [f64; 3],
    pub(crate) gripper: f64,
    /// Steps to hold here once reached (gripper closing or opening).
    pub(crate) dwell: u32,
}

/// Per-episode randomisation drawn from the seed.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Jitter {
    /// Offset of approach points, metres, in x and y.
    pub(crate) offset: [f64; 2],
    /// Safe height above targets, metres.
    pub(crate) clearance: f64,
}

const GRIPPER_STEPS: u32 = 3;
/// Distance the drawer is pulled open / pushed shut along its axis.
const DRAWER_TRAVEL: f64 = 0.15;

/// Horizontal unit vector from `from` to `to` (x axis when they coincide).
fn direction(from: [f64; 3], to: [f64; 3]) -> [f64; 2] {
    let d = [to[0] - from[0], to[1] - from[1]];
    let n = (d[0] * d[0] + d[1] * d[1]).sqrt();
    if n < 1e-6 { [1.0, 0.0] } else { [d[0] / n, d[1] / n] }
}

/// The drawer's opening axis: horizontally from the drawer towards the robot base (origin).
fn outward(drawer: [f64; 3]) -> [f64; 2] {
    direction(drawer, [0.0, 0.0, drawer[2]])
}

fn at(p: [f64; 3], dxy: [f64; 2], dz: f64, gripper: f64, dwell: u32) -> Waypoint {
    Waypoint { position: [p[0] + dxy[0], p[1] + dxy[1], p[2] + dz], gripper, dwell }
}

/// The waypoints of subgoal `index` of `plan`, from the scene's current poses and the TCP.
pub(crate) fn waypoints(
    plan: &Plan,
    index: usize,
    scene: &dyn DemoScene,
    tcp: [f64; 3],
    gripper: f64,
    jitter: Jitter,
) -> Result<Vec<Waypoint>, String> {
    let subgoal: &Subgoal = &plan.subgoals[index];
    let pose = |name: &str| {
        scene
            .object_pose(name)
            .map(|p| p.position)
            .ok_or_else(|| format!("the scene has no object {name:?} (subgoal {index}: {:?})", subgoal.text))
    };
    let target = pose(&subgoal.target)?;
    let j = [jitter.offset[0] * 0.3, jitter.offset[1] * 0.3];
    let up = jitter.clearance;
    let wp = match subgoal.primitive {
        Primitive::Approach => {
            let next = plan.subgoals.get(index + 1);
            match next.map(|s| s.primitive) {
                Some(Primitive::Push) => {
                    // Behind the object, on the far side from the push goal.
                    let goal = pose(&next.map(|s| s.target.clone()).unwrap_or_default())?;
                    let d = direction(target, goal);
                    let behind = [-d[0] * 0.07 + j[0], -d[1] * 0.07 + j[1]];
                    vec![at(target, behind, up, 1.0, 0), at(target, behind, 0.0, 0.0, 0)]
                }
                Some(Primitive::Close) => {
                    // Beyond the open fixture's front, at its height, ready to push it shut.
                    let o = outward(target);
                    let front = [o[0] * 0.06 + j[0], o[1] * 0.06 + j[1]];
                    vec![at(target, front, up, 1.0, 0), at(target, front, 0.0, 0.0, 0)]
                }
                _ => vec![at(target, j, up, 1.0, 0)],
            }
        }
        Primitive::Grasp => vec![
            at(target, j, up, 1.0, 0),
            at(target, j, 0.0, 1.0, 0),
            at(target, j, 0.0, 0.0, GRIPPER_STEPS),
        ],
        Primitive::Lift => vec![Waypoint { position: [tcp[0], tcp[1], target[2] + up], gripper: 0.0, dwell: 0 }],
        Primitive::MoveAbove => {
            let z = tcp[2].max(target[2] + up);
            vec![Waypoint { position: [target[0] + j[0], target[1] + j[1], z], gripper: 0.0, dwell: 0 }]
        }
        Primitive::Place => vec![at(target, j, 0.05, 0.0, 0)],
        Primitive::Release => vec![Waypoint { position: tcp, gripper: 1.0, dwell: GRIPPER_STEPS }],
        Primitive::Push => {
            // Push the held-back object to the goal: the TCP follows the object's offset.
            let d = direction(tcp, target);
            vec![at(target, [-d[0] * 0.035, -d[1] * 0.035], tcp[2] - target[2], 0.0, 0)]
        }
        Primitive::Pull => {
            let o = outward(target);
            vec![Waypoint {
                position: [tcp[0] + o[0] * DRAWER_TRAVEL, tcp[1] + o[1] * DRAWER_TRAVEL, tcp[2]],
                gripper: 0.0,
                dwell: 0,
            }]
        }
        Primitive::Close => {
            let o = outward(target);
            vec![Waypoint {
                position: [tcp[0] - o[0] * DRAWER_TRAVEL, tcp[1] - o[1] * DRAWER_TRAVEL, tcp[2]],
                gripper,
                dwell: 0,
            }]
        }
        Primitive::Retreat => {
            let away = direction(target, tcp);
            vec![Waypoint {
                position: [tcp[0] + away[0] * 0.1, tcp[1] + away[1] * 0.1, tcp[2] + up * 0.5],
                gripper,
                dwell: 0,
            }]
        }
    };
    Ok(wp)
}
