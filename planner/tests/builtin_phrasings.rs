//! The built-in planner against many phrasings per task family, and its refusals.

use sadp_core::{Primitive, TaskId};
use sadp_planner::{BuiltinPlanner, PlanError, Planner, plan_for_task, task_objects};

const PHRASINGS: &[(TaskId, &[&str])] = &[
    (
        TaskId::PutRubbishInBin,
        &[
            "put the rubbish in the bin",
            "throw the rubbish away",
            "Throw away the trash.",
            "drop the garbage into the dustbin",
            "please put the litter in the trash can",
            "bin the rubbish",
            "put the rubbish in the rubbish bin",
            "toss the crumpled paper into the wastebasket",
        ],
    ),
    (
        TaskId::SlideBlockToTarget,
        &[
            "slide the block to the target",
            "slide the block onto the target",
            "push the cube to the goal",
            "Move the red block onto the target square!",
            "shove the brick onto the marker",
            "nudge the block to the target zone",
        ],
    ),
    (
        TaskId::MeatOffGrill,
        &[
            "take the meat off the grill",
            "remove the chicken from the barbecue",
            "get the steak off the grill",
            "lift the sausage off the bbq",
            "clear the meat from the grill",
        ],
    ),
    (
        TaskId::OpenDrawer,
        &[
            "open the drawer",
            "Open the drawer, please.",
            "pull the drawer open",
            "pull out the drawer",
            "pull the drawer handle",
        ],
    ),
    (
        TaskId::CloseDrawer,
        &[
            "close the drawer",
            "shut the drawer",
            "push the drawer closed",
            "push the drawer shut",
            "close the open drawer",
        ],
    ),
    (
        TaskId::PutItemInDrawer,
        &[
            "put the item in the drawer",
            "place the object inside the drawer",
            "store the thing in the drawer",
            "open the drawer and put the item inside",
            "stow the item in the drawer",
            "put it in the drawer",
        ],
    ),
    (
        TaskId::SpongeInPlate,
        &[
            "put the sponge in the plate",
            "place the sponge on the plate",
            "put the sponge onto the dish",
            "move the sponge to the plate",
        ],
    ),
    (
        TaskId::ToyInBoxClose,
        &[
            "put the toy in the box and close it",
            "put the teddy bear into the box and shut the lid",
            "place the toy inside the container and close the lid",
            "pack the toy in the toy box and close it",
            "put the toy in the box",
        ],
    ),
    (
        TaskId::ToyInDrawerClose,
        &[
            "put the toy in the drawer and close it",
            "place the doll in the drawer and shut it",
            "put the toy into the drawer, then close the drawer",
            "stow the toy in the drawer and push it shut",
        ],
    ),
];

#[test]
fn every_phrasing_maps_to_its_family_and_plan() {
    let planner = BuiltinPlanner::new();
    for (task, phrasings) in PHRASINGS {
        for text in *phrasings {
            let got = planner
                .classify(text)
                .unwrap_or_else(|e| panic!("{text:?}: {e}"));
            assert_eq!(got, *task, "{text:?}");
            let plan = planner.plan(text, &[]).unwrap();
            assert_eq!(
                plan.instruction,
                text.trim(),
                "the operator's wording is kept"
            );
            assert_eq!(plan, plan_for_task(*task, text).unwrap());
        }
    }
    assert_eq!(
        PHRASINGS.iter().map(|(t, _)| *t).collect::<Vec<_>>(),
        TaskId::ALL.to_vec(),
        "every family is covered"
    );
}

#[test]
fn canonical_instructions_classify_as_their_own_family() {
    let planner = BuiltinPlanner::new();
    for task in TaskId::ALL {
        assert_eq!(planner.classify(task.instruction()).unwrap(), task);
    }
}

#[test]
fn plans_follow_the_task_structure() {
    let planner = BuiltinPlanner::new();
    let plan = planner.plan("throw the rubbish away", &[]).unwrap();
    let prims: Vec<_> = plan.subgoals.iter().map(|s| s.primitive).collect();
    assert_eq!(
        prims,
        [
            Primitive::Grasp,
            Primitive::Lift,
            Primitive::MoveAbove,
            Primitive::Release
        ]
    );
    assert_eq!(plan.objects, ["rubbish", "bin"]);
    assert_eq!(plan.subgoals[0].text, "grasp the rubbish");

    let drawer = planner.plan("put the item in the drawer", &[]).unwrap();
    let pull = drawer
        .subgoals
        .iter()
        .position(|s| s.primitive == Primitive::Pull)
        .unwrap();
    let grasp_item = drawer
        .subgoals
        .iter()
        .position(|s| s.target == "item")
        .unwrap();
    assert!(
        pull < grasp_item,
        "the drawer is opened before the item is picked"
    );
    assert_eq!(
        drawer.subgoals.last().unwrap().primitive,
        Primitive::Release
    );
}

#[test]
fn refusals_are_clear_and_list_what_is_understood() {
    let planner = BuiltinPlanner::new();
    let cases = [
        ("", "empty"),
        ("   ", "empty"),
        ("make me a sandwich", "no known object"),
        ("do a backflip", "no known object"),
        (
            "put the rubbish in the bin and open the drawer",
            "more than one task",
        ),
        ("don't open the drawer", "negated"),
        ("put the meat on the grill", "only taking the meat off"),
        (
            "take the rubbish out of the bin",
            "only putting rubbish into the bin",
        ),
        ("the drawer", "open or close"),
        ("open and close the drawer", "both open and close"),
        ("put the item away", "where the item goes"),
    ];
    for (text, reason) in cases {
        let err = planner.plan(text, &[]).unwrap_err();
        assert!(
            matches!(err, PlanError::Unrecognised { .. }),
            "{text:?}: {err:?}"
        );
        let msg = err.to_string();
        assert!(msg.contains(reason), "{text:?}: {msg}");
        assert!(
            msg.contains("\"open the drawer\""),
            "lists what it understands: {msg}"
        );
        assert!(
            msg.contains("\"put the toy in the drawer and close it\""),
            "{msg}"
        );
    }
}

#[test]
fn scene_objects_are_checked() {
    let planner = BuiltinPlanner::new();
    let scene: Vec<String> = task_objects(TaskId::PutRubbishInBin)
        .iter()
        .map(|s| (*s).to_owned())
        .collect();
    assert!(planner.plan("put the rubbish in the bin", &scene).is_ok());
    let err = planner.plan("open the drawer", &scene).unwrap_err();
    let msg = err.to_string();
    assert!(msg.contains("\"drawer\" is not in the scene"), "{msg}");
    assert!(msg.contains("rubbish, bin"), "{msg}");
}
