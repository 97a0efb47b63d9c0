//! The plan of each of the nine task families: scene object names and subgoals.
//!
//! The object names are those of the simulator's scenes (`TaskId::scene_objects` in core, documented in
//! docs/ARCHITECTURE.md); the primitives are the closed vocabulary of [`Primitive`], each judged
//! complete by the simulator.

use sadp_core::{Plan, Primitive, Subgoal, TaskId};

use crate::PlanError;

/// Every object name any task family uses, as the simulator names it.
pub const OBJECT_NAMES: [&str; 15] = [
    "rubbish", "bin", "block", "target", "meat", "grill", "plate", "drawer", "handle", "cabinet",
    "item", "sponge", "toy", "box", "lid",
];

/// The objects of a task family's scene that its plan names, in plan order: the simulator's
/// scene objects, so planner and simulator cannot disagree.
pub fn task_objects(task: TaskId) -> &'static [&'static str] {
    task.scene_objects()
}

/// (primitive, target, subgoal text) of each subgoal of a task family, in order.
fn steps(task: TaskId) -> &'static [(Primitive, &'static str, &'static str)] {
    use Primitive::*;
    match task {
        TaskId::PutRubbishInBin => &[
            (Grasp, "rubbish", "grasp the rubbish"),
            (Lift, "rubbish", "lift the rubbish to a safe height"),
            (MoveAbove, "bin", "move the rubbish above the bin"),
            (Release, "bin", "release the rubbish into the bin"),
        ],
        TaskId::SlideBlockToTarget => &[
            (Approach, "block", "move the gripper behind the block"),
            (Push, "target", "push the block onto the target"),
            (Retreat, "block", "move the gripper away from the block"),
        ],
        TaskId::MeatOffGrill => &[
            (Grasp, "meat", "grasp the meat on the grill"),
            (Lift, "meat", "lift the meat off the grill"),
            (Retreat, "grill", "carry the meat away from the grill"),
            (Release, "meat", "put the meat down beside the grill"),
        ],
        TaskId::OpenDrawer => &[
            (Grasp, "handle", "grasp the drawer handle"),
            (Pull, "drawer", "pull the drawer open"),
            (Release, "handle", "let go of the handle"),
        ],
        TaskId::CloseDrawer => &[
            (
                Approach,
                "drawer",
                "move the gripper to the front of the open drawer",
            ),
            (Close, "drawer", "push the drawer shut"),
            (Retreat, "drawer", "move the gripper away from the drawer"),
        ],
        TaskId::PutItemInDrawer => &[
            (Grasp, "handle", "grasp the drawer handle"),
            (Pull, "drawer", "pull the drawer open"),
            (Release, "handle", "let go of the handle"),
            (Grasp, "item", "grasp the item"),
            (Lift, "item", "lift the item"),
            (MoveAbove, "drawer", "move the item above the open drawer"),
            (Release, "drawer", "drop the item into the drawer"),
        ],
        TaskId::SpongeInPlate => &[
            (Grasp, "sponge", "grasp the sponge"),
            (Lift, "sponge", "lift the sponge"),
            (MoveAbove, "plate", "move the sponge above the plate"),
            (Place, "plate", "lower the sponge onto the plate"),
            (Release, "plate", "release the sponge on the plate"),
        ],
        TaskId::ToyInBoxClose => &[
            (Grasp, "toy", "grasp the toy"),
            (Lift, "toy", "lift the toy"),
            (MoveAbove, "box", "move the toy above the box"),
            (Release, "box", "drop the toy into the box"),
            (Approach, "lid", "move the gripper behind the open lid"),
            (Close, "lid", "close the lid of the box"),
        ],
        TaskId::ToyInDrawerClose => &[
            (Grasp, "toy", "grasp the toy"),
            (Lift, "toy", "lift the toy"),
            (MoveAbove, "drawer", "move the toy above the open drawer"),
            (Release, "drawer", "drop the toy into the drawer"),
            (
                Approach,
                "drawer",
                "move the gripper to the front of the drawer",
            ),
            (Close, "drawer", "push the drawer shut"),
        ],
    }
}

/// The plan of a task family for `instruction` (the operator's wording is kept as the plan's
/// instruction; subgoal texts are the family's).
pub fn plan_for_task(task: TaskId, instruction: &str) -> Result<Plan, PlanError> {
    let instruction = if instruction.trim().is_empty() {
        task.instruction()
    } else {
        instruction.trim()
    };
    let subgoals = steps(task)
        .iter()
        .map(|&(primitive, target, text)| Subgoal {
            text: text.to_owned(),
            primitive,
            target: target.to_owned(),
        })
        .collect();
    let objects = task_objects(task).iter().map(|s| (*s).to_owned()).collect();
    Plan::new(instruction, objects, subgoals).map_err(|source| PlanError::InvalidPlan {
        source,
        excerpt: format!("built-in plan of {task}"),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_family_has_a_valid_plan_over_known_objects() {
        for task in TaskId::ALL {
            let plan = plan_for_task(task, "").unwrap();
            assert_eq!(plan.instruction, task.instruction());
            assert!(plan.subgoals.len() >= 3, "{task}: {}", plan.subgoals.len());
            for o in &plan.objects {
                assert!(OBJECT_NAMES.contains(&o.as_str()), "{task}: {o}");
            }
            // The plan lists the scene's objects (their points are the policy's target points;
            // e.g. a drawer's handle is listed even when every subgoal names the drawer), and
            // every subgoal acts on one of them.
            let scene: Vec<&str> = task.scene_objects().to_vec();
            let listed: Vec<&str> = plan.objects.iter().map(String::as_str).collect();
            assert_eq!(listed, scene, "{task}");
            for s in &plan.subgoals {
                assert!(plan.objects.contains(&s.target), "{task}: {}", s.target);
            }
        }
    }

    #[test]
    fn subgoal_texts_are_distinct_within_a_plan() {
        for task in TaskId::ALL {
            let texts = plan_for_task(task, "").unwrap().texts();
            let mut unique = texts.clone();
            unique.sort();
            unique.dedup();
            assert_eq!(unique.len(), texts.len(), "{task}");
        }
    }
}
