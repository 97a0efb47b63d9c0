//! The perception screen and the Plan screen's known tasks, through `update` and `on_event`
//! without workers (the commands sent to the robot worker are checked instead).

use std::collections::BTreeMap;

use sadp_panes::Screen;
use sadp_panes::perception::{CameraLine, TargetPick};
use sadp_panes::status::Level;
use sadp_perception::{ClusterSummary, PerceptionListing};

use super::tests::{app, event, planned, run};
use crate::action::Action;
use crate::report::{Event, PerceptionReport};
use crate::workers::perception::PerceptionCmd;
use crate::workers::robot::RobotCmd;

fn listing(picks: &[(&str, Option<usize>)]) -> PerceptionListing {
    let cluster = |index, centroid, points| ClusterSummary {
        index,
        centroid,
        size: [0.05, 0.04, 0.04],
        points,
        pixel_box: [10, 10, 40, 40],
    };
    PerceptionListing {
        serial: Some("135622070412".into()),
        t: 12.3,
        image_size: (640, 480),
        clusters: vec![
            cluster(0, [0.51, 0.18, 0.06], 2841),
            cluster(1, [0.40, -0.10, 0.02], 612),
        ],
        picks: picks
            .iter()
            .map(|(o, c)| ((*o).to_owned(), *c))
            .collect::<BTreeMap<_, _>>(),
    }
}

fn perception_cmd(rx: &std::sync::mpsc::Receiver<RobotCmd>) -> Option<PerceptionCmd> {
    rx.try_iter().find_map(|c| match c {
        RobotCmd::Perception(p) => Some(p),
        _ => None,
    })
}

#[test]
fn the_plan_screen_lists_all_nine_known_tasks() {
    let (app, _rx) = app();
    assert_eq!(app.ui.task.examples.len(), sadp_core::TaskId::ALL.len());
    assert_eq!(app.ui.task.examples.len(), 9);
    let text = crate::view::screen_text(&app, crate::view::SNAPSHOT_SIZE);
    for task in sadp_core::TaskId::ALL {
        assert!(
            text.contains(task.instruction()),
            "{task:?} missing from the Plan screen:\n{text}"
        );
    }
}

#[test]
fn the_operator_picks_a_cluster_for_each_plan_object() {
    let (mut app, rx) = app();
    planned(&mut app);
    run(&mut app, Action::Screen(Screen::Perception));
    assert_eq!(
        perception_cmd(&rx),
        Some(PerceptionCmd::List),
        "showing it captures"
    );
    assert_eq!(app.ui.perception.camera, CameraLine::Unknown);
    // The draft plan's objects are the targets, none picked yet.
    let objects: Vec<&str> = app
        .ui
        .perception
        .targets
        .iter()
        .map(|t| t.object.as_str())
        .collect();
    assert_eq!(objects, ["rubbish", "bin"]);

    let shown = |e| {
        Event::Perception(PerceptionReport::Listing {
            listing: e,
            note: None,
        })
    };
    event(&mut app, shown(listing(&[("bin", Some(0))])));
    let p = &app.ui.perception;
    assert!(matches!(&p.camera, CameraLine::Camera(d) if d.contains("640×480")));
    assert_eq!(p.clusters.len(), 2);
    assert_eq!(p.targets[0].pick, TargetPick::Unpicked);
    assert_eq!(p.targets[1].pick, TargetPick::Cluster(0));

    // ↓ selects cluster #1, enter picks it for the selected object (the rubbish).
    run(&mut app, Action::ClusterDown);
    run(&mut app, Action::ClusterDown);
    assert_eq!(app.ui.perception.selected, 1, "stops at the last cluster");
    run(&mut app, Action::PickSelected);
    assert_eq!(
        perception_cmd(&rx),
        Some(PerceptionCmd::Pick {
            object: "rubbish".into(),
            index: 1
        })
    );
    run(&mut app, Action::TargetNext);
    run(&mut app, Action::TargetNext);
    assert_eq!(app.ui.perception.target, 1, "stops at the last object");

    // An object the plan does not name is refused before anything is sent.
    run(&mut app, Action::Pick("lid".into(), 0));
    let (level, text) = app.ui.status.message.clone().unwrap();
    assert_eq!(level, Level::Error);
    assert!(
        text.contains("no object \"lid\" (its objects: rubbish, bin)"),
        "{text}"
    );
    assert_eq!(perception_cmd(&rx), None);

    // A lost target shows as lost; a refused pick leaves the listing as it was.
    event(
        &mut app,
        shown(listing(&[("rubbish", Some(1)), ("bin", None)])),
    );
    assert_eq!(app.ui.perception.targets[0].pick, TargetPick::Cluster(1));
    assert_eq!(app.ui.perception.targets[1].pick, TargetPick::Lost);
    event(
        &mut app,
        Event::Perception(PerceptionReport::Refused(
            "no cluster #7 for \"bin\"".into(),
        )),
    );
    assert_eq!(app.ui.perception.clusters.len(), 2);
    let text = crate::view::screen_text(&app, crate::view::SNAPSHOT_SIZE);
    assert!(
        text.contains("bin = LOST") && text.contains("rubbish = #1"),
        "{text}"
    );

    // A failed capture says so and lists nothing.
    event(
        &mut app,
        Event::Perception(PerceptionReport::Failed(
            "the newest frame is 0.93 s old".into(),
        )),
    );
    assert!(matches!(app.ui.perception.camera, CameraLine::Failed(_)));
    assert!(app.ui.perception.clusters.is_empty());
}

#[test]
fn without_a_camera_the_pane_says_where_target_points_come_from() {
    let (mut app, _rx) = app();
    run(&mut app, Action::Screen(Screen::Perception));
    event(
        &mut app,
        Event::Perception(PerceptionReport::NoCamera(
            "--robot sim takes its target points from the scene itself".into(),
        )),
    );
    let text = crate::view::screen_text(&app, crate::view::SNAPSHOT_SIZE);
    assert!(
        text.contains("no camera pipeline: --robot sim takes its target points"),
        "{text}"
    );
    assert!(text.contains("7:Perception"), "{text}");
    assert!(text.contains("c capture_clusters"), "the help line: {text}");
}
