//! The heuristic motion planner of each primitive: a few Cartesian waypoints computed from the
//! privileged object geometry when the subgoal starts, with small seeded randomisation. The
//! geometry follows the simulator's scenes (docs/ARCHITECTURE.md, `sadp-sim`): z up,
//! table at z = 0, the robot at the origin, cabinets and drawers facing −x, the lid hinged at the
//! box's +x top edge.

use sadp_core::{Plan, Primitive};

use sadp_robot::DemoScene;

/// A waypoint: TCP position (metres, world frame) and gripper command (1 open, 0 closed) held
/// while travelling to it and for `dwell` steps after arriving.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Waypoint {
    pub(crate) position: [f64; 3],
    pub(crate) gripper: f64,
    pub(crate) dwell: u32,
}

/// Per-episode randomisation drawn from the seed.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Jitter {
    /// Offset of approach and drop points, metres, in x and y (a few millimetres).
    pub(crate) offset: [f64; 2],
    /// Extra safe height, metres.
    pub(crate) clearance: f64,
}

/// Steps the gripper needs to close or open.
const GRIPPER_STEPS: u32 = 4;
/// Travel of the simulator's drawers (m).
const DRAWER_TRAVEL: f64 = 0.18;
/// Height objects are carried at.
const CARRY_Z: f64 = 0.2;

fn wp(position: [f64; 3], gripper: f64) -> Waypoint {
    Waypoint {
        position,
        gripper,
        dwell: 0,
    }
}

fn centre((lo, hi): ([f64; 3], [f64; 3])) -> [f64; 3] {
    std::array::from_fn(|i| (lo[i] + hi[i]) / 2.0)
}

/// Horizontal unit vector from `from` to `to` (+y when they coincide).
fn direction(from: [f64; 3], to: [f64; 3]) -> [f64; 2] {
    let d = [to[0] - from[0], to[1] - from[1]];
    let n = d[0].hypot(d[1]);
    if n < 1e-6 {
        [0.0, 1.0]
    } else {
        [d[0] / n, d[1] / n]
    }
}

/// The waypoints of subgoal `index` of `plan`, from the scene's current geometry and the TCP.
pub(crate) fn waypoints(
    plan: &Plan,
    index: usize,
    scene: &dyn DemoScene,
    tcp: [f64; 3],
    held: Option<([f64; 3], [f64; 3])>,
    jitter: Jitter,
) -> Result<Vec<Waypoint>, String> {
    let subgoal = &plan.subgoals[index];
    let aabb = |name: &str| {
        scene.object_aabb(name).ok_or_else(|| {
            format!(
                "the scene has no object {name:?} (subgoal {index}: {:?})",
                subgoal.text
            )
        })
    };
    let box_ = aabb(&subgoal.target)?;
    let target = centre(box_);
    let [jx, jy] = jitter.offset;
    let carry = CARRY_Z + jitter.clearance;
    let rise = |z: f64| wp([tcp[0], tcp[1], tcp[2].max(z)], 1.0);
    // Half height of the held object (the TCP is at its centre).
    let held_half = held.map(|(lo, hi)| (hi[2] - lo[2]) / 2.0).unwrap_or(0.02);
    let path = match subgoal.primitive {
        Primitive::Grasp => {
            let above = target[2] + 0.12;
            let at = [target[0] + jx * 0.3, target[1] + jy * 0.3, target[2]];
            vec![
                rise(above),
                wp([at[0], at[1], above], 1.0),
                wp(at, 1.0),
                Waypoint {
                    position: at,
                    gripper: 0.0,
                    dwell: GRIPPER_STEPS,
                },
            ]
        }
        Primitive::Lift => vec![wp([tcp[0], tcp[1], carry], 0.0)],
        Primitive::MoveAbove => {
            let d = scene
                .drop_point(&subgoal.target)
                .unwrap_or([target[0], target[1], box_.1[2]]);
            let z = carry.max(d[2] + 0.08);
            vec![
                wp([tcp[0], tcp[1], z.max(tcp[2])], 0.0),
                wp([d[0] + jx, d[1] + jy, z], 0.0),
            ]
        }
        Primitive::Place => {
            let d = scene
                .drop_point(&subgoal.target)
                .unwrap_or([target[0], target[1], box_.1[2]]);
            vec![wp([d[0] + jx, d[1] + jy, d[2] + held_half + 0.006], 0.0)]
        }
        Primitive::Release => {
            let previous = index.checked_sub(1).map(|i| plan.subgoals[i].primitive);
            let grasped = plan.subgoals[..index]
                .iter()
                .rev()
                .find(|s| s.primitive == Primitive::Grasp)
                .is_some_and(|s| s.target == subgoal.target);
            let at = match (previous, held) {
                // Releasing the held object itself: put it down on the table where the TCP is.
                (_, Some(_)) if grasped && subgoal.target != "handle" => {
                    [tcp[0], tcp[1], held_half + 0.018]
                }
                (Some(Primitive::MoveAbove), Some(_)) => {
                    let d = scene.drop_point(&subgoal.target).unwrap_or(tcp);
                    [d[0] + jx, d[1] + jy, tcp[2]]
                }
                _ => tcp,
            };
            vec![
                wp(at, 0.0),
                Waypoint {
                    position: at,
                    gripper: 1.0,
                    dwell: GRIPPER_STEPS,
                },
            ]
        }
        Primitive::Approach => {
            let next = plan.subgoals.get(index + 1);
            match (next.map(|s| s.primitive), subgoal.target.as_str()) {
                (Some(Primitive::Push), _) => {
                    // Behind the object, on the far side from the push goal, gripper closed.
                    let goal = centre(aabb(&next.map(|s| s.target.clone()).unwrap_or_default())?);
                    let d = direction(target, goal);
                    let behind = [target[0] - d[0] * 0.07 + jx * 0.3, target[1] - d[1] * 0.07];
                    vec![
                        wp([tcp[0], tcp[1], tcp[2].max(0.12)], 0.0),
                        wp([behind[0], behind[1], 0.12], 0.0),
                        wp([behind[0], behind[1], 0.02], 0.0),
                    ]
                }
                (_, "lid") => {
                    // Behind the open lid (beyond the hinge at the box's +x top edge).
                    let (_, hi) = aabb("box")?;
                    let b = centre(aabb("box")?);
                    let x = hi[0] + 0.08;
                    vec![
                        wp([tcp[0], tcp[1], tcp[2].max(0.3)], 0.0),
                        wp([b[0], b[1], 0.3], 0.0),
                        wp([x, b[1], 0.3], 0.0),
                        wp([x, b[1], 0.19], 0.0),
                    ]
                }
                _ => {
                    // In front of the open drawer (its front plate faces −x), beside the handle.
                    let front = box_.0[0];
                    let y = target[1] + 0.07 + jy * 0.3;
                    vec![
                        wp([tcp[0], tcp[1], tcp[2].max(0.2)], 0.0),
                        wp([front - 0.04, y, 0.2], 0.0),
                        wp([front - 0.04, y, 0.06], 0.0),
                    ]
                }
            }
        }
        Primitive::Push => {
            // The TCP, behind the object, pushes it until its centre is over the goal.
            let pushed = plan.subgoals[..index]
                .iter()
                .rev()
                .find(|s| s.primitive == Primitive::Approach)
                .map(|s| s.target.clone())
                .unwrap_or_default();
            let obj = centre(aabb(&pushed)?);
            let d = direction(obj, target);
            let end = [target[0] - d[0] * 0.037, target[1] - d[1] * 0.037, 0.02];
            vec![wp([tcp[0], tcp[1], 0.02], 0.0), wp(end, 0.0)]
        }
        Primitive::Pull => {
            vec![Waypoint {
                position: [tcp[0] - DRAWER_TRAVEL - 0.005, tcp[1], tcp[2]],
                gripper: 0.0,
                dwell: 0,
            }]
        }
        Primitive::Close if subgoal.target == "lid" || subgoal.target == "box" => {
            let (_, hi) = aabb("box")?;
            vec![
                wp([tcp[0], tcp[1], 0.19], 0.0),
                wp([hi[0] - 0.06, tcp[1], 0.19], 0.0),
            ]
        }
        Primitive::Close => {
            let opening = scene.drawer_opening().unwrap_or(1.0) * DRAWER_TRAVEL;
            let front = box_.0[0];
            vec![
                wp([tcp[0], tcp[1], 0.06], 0.0),
                wp([front - 0.012 + opening + 0.004, tcp[1], 0.06], 0.0),
            ]
        }
        Primitive::Retreat => {
            let g = if held.is_some() { 0.0 } else { 1.0 };
            if held.is_some() {
                // Carry the held object clear of the target, to the robot's side of it in −y.
                let y = box_.0[1] - 0.1 - jy.abs();
                vec![
                    wp([tcp[0], tcp[1], carry.max(tcp[2])], g),
                    wp([target[0], y, carry], g),
                ]
            } else {
                let away = direction(target, tcp);
                let to = [
                    tcp[0] + away[0] * 0.12,
                    tcp[1] + away[1] * 0.12,
                    tcp[2] + 0.1,
                ];
                vec![wp(to, g)]
            }
        }
    };
    Ok(path)
}
