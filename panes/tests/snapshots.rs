//! Snapshot tests of every pane in its key states, drawn at a fixed size into a ratatui buffer
//! and compared as text (gitui style). Review changes with `cargo insta review` or by reading
//! the `.snap` files.

use ratatui::buffer::Buffer;
use ratatui::layout::Rect;

use sadp_panes::annotation::{AnnotationState, SegmentRow};
use sadp_panes::episodes::{EpisodeRow, EpisodesState};
use sadp_panes::perception::{CameraLine, ClusterRow, PerceptionState, TargetPick, TargetRow};
use sadp_panes::plan::{PlanRow, PlanState};
use sadp_panes::queue::{BundleRow, Progress, QueueRow, QueueState};
use sadp_panes::rollout::{PolicyLine, RolloutState, RunMode, ScoreSample, SwitchControl};
use sadp_panes::status::{Level, StatusState};
use sadp_panes::task::TaskState;
use sadp_panes::teleop::TeleopState;
use sadp_panes::{Screen, ScreenState, buffer_to_text};

fn draw(w: u16, h: u16, f: impl FnOnce(Rect, &mut Buffer)) -> String {
    let area = Rect::new(0, 0, w, h);
    let mut buf = Buffer::empty(area);
    f(area, &mut buf);
    buffer_to_text(&buf)
}

fn rubbish_rows() -> Vec<PlanRow> {
    [
        ("grasp the rubbish", "grasp", "rubbish"),
        ("lift the rubbish to a safe height", "lift", "rubbish"),
        ("move the rubbish above the bin", "move_above", "bin"),
        ("release the rubbish into the bin", "release", "bin"),
    ]
    .iter()
    .map(|(t, p, o)| PlanRow {
        text: (*t).into(),
        primitive: (*p).into(),
        target: (*o).into(),
    })
    .collect()
}

fn rollout_state() -> RolloutState {
    RolloutState {
        robot: "sim".into(),
        policy: PolicyLine::Loaded("policies/default (sadp)".into()),
        mode: RunMode::Running,
        switch: SwitchControl::Auto,
        step: 42,
        max_steps: 300,
        // Three subgoals, each ending on a dip under tau that the switcher took.
        scores: (0..60)
            .map(|i| ScoreSample {
                p_t: Some(if i % 20 == 19 {
                    0.05
                } else {
                    0.95 - (i % 20) as f32 * 0.04
                }),
                subgoal: i / 20,
                switched: i % 20 == 19,
                operator: false,
            })
            .collect(),
        tau: 0.2,
        active: Some((2, "move the rubbish above the bin".into())),
        n_subgoals: 4,
        last_action: Some([0.412, -0.105, 0.300, 0.0, 1.0, 0.0, 0.0, 0.0]),
        latency_ms: Some(23.4),
        recording: Some("20261213T034000Z-put_rubbish_in_bin-s0.mcap".into()),
        judged: None,
        operator_since: None,
    }
}

#[test]
fn task_pane() {
    let typing = TaskState {
        input: "put the rubbish in the bin".into(),
        editing: true,
        planner: "builtin".into(),
        planning: false,
        examples: vec!["open the drawer".into(), "close the drawer".into()],
    };
    insta::assert_snapshot!(
        "task_typing",
        draw(60, 8, |a, b| sadp_panes::task::render(&typing, a, b))
    );
    let planning = TaskState {
        editing: false,
        planning: true,
        examples: vec![],
        ..typing
    };
    insta::assert_snapshot!(
        "task_planning",
        draw(60, 4, |a, b| sadp_panes::task::render(&planning, a, b))
    );
}

#[test]
fn plan_pane() {
    let empty = PlanState::default();
    insta::assert_snapshot!(
        "plan_empty",
        draw(70, 4, |a, b| sadp_panes::plan::render(&empty, a, b))
    );
    let review = PlanState {
        instruction: "put the rubbish in the bin".into(),
        rows: rubbish_rows(),
        selected: 1,
        ..PlanState::default()
    };
    insta::assert_snapshot!(
        "plan_review",
        draw(70, 7, |a, b| sadp_panes::plan::render(&review, a, b))
    );
    let rewording = PlanState {
        editing: Some("lift it high".into()),
        ..review.clone()
    };
    insta::assert_snapshot!(
        "plan_rewording",
        draw(70, 7, |a, b| sadp_panes::plan::render(&rewording, a, b))
    );
    let active = PlanState {
        accepted: true,
        active: Some(2),
        ..review
    };
    insta::assert_snapshot!(
        "plan_active",
        draw(70, 7, |a, b| sadp_panes::plan::render(&active, a, b))
    );
}

#[test]
fn rollout_pane() {
    let running = rollout_state();
    insta::assert_snapshot!(
        "rollout_running",
        draw(80, 14, |a, b| sadp_panes::rollout::render(&running, a, b))
    );
    let no_policy = RolloutState {
        policy: PolicyLine::Missing("no policy bundle at policies/default".into()),
        mode: RunMode::Idle,
        step: 0,
        scores: vec![],
        last_action: None,
        latency_ms: None,
        active: Some((0, "grasp the rubbish".into())),
        recording: None,
        ..rollout_state()
    };
    insta::assert_snapshot!(
        "rollout_no_policy",
        draw(80, 12, |a, b| sadp_panes::rollout::render(&no_policy, a, b))
    );
    let stopped = RolloutState {
        mode: RunMode::EStopped,
        switch: SwitchControl::Hold,
        ..rollout_state()
    };
    insta::assert_snapshot!(
        "rollout_estop_hold",
        draw(80, 12, |a, b| sadp_panes::rollout::render(&stopped, a, b))
    );
    let done = RolloutState {
        mode: RunMode::Done,
        active: None,
        judged: Some(false),
        ..rollout_state()
    };
    insta::assert_snapshot!(
        "rollout_done",
        draw(80, 12, |a, b| sadp_panes::rollout::render(&done, a, b))
    );
}

#[test]
fn rollout_chart_draws_p_t_as_a_line_with_tau_and_the_switch() {
    // 0.95, then a fall to 0.05 that ends subgoal 1, then subgoal 2 at 0.9: two steps a column.
    let sample = |p: f32, subgoal, switched| ScoreSample {
        p_t: Some(p),
        subgoal,
        switched,
        operator: false,
    };
    let state = RolloutState {
        scores: vec![
            sample(0.95, 0, false),
            sample(0.95, 0, false),
            sample(0.05, 0, true),
            sample(0.9, 1, false),
            sample(0.9, 1, false),
        ],
        tau: 0.5,
        n_subgoals: 2,
        ..RolloutState::default()
    };
    let area = Rect::new(0, 0, 40, 12);
    let mut buf = Buffer::empty(area);
    sadp_panes::rollout::render(&state, area, &mut buf);
    let text = buffer_to_text(&buf);
    insta::assert_snapshot!("rollout_chart_switch", text);
    // Inside the border: 4 info rows, the plot (4 rows), the band row, the action line.
    let plot_left = 1 + 5;
    let rows: Vec<&str> = text.lines().collect();
    let tau_row = rows.iter().position(|l| l.starts_with("│tau")).unwrap();
    let switch_col = rows[tau_row].chars().position(|c| c == '×');
    assert_eq!(
        switch_col,
        Some(plot_left + 1),
        "the switch step's column: {text}"
    );
    let band = rows.iter().position(|l| l.starts_with("│sg")).unwrap();
    assert!(
        rows[band].contains("1 2"),
        "subgoal 1 then 2 under the plot: {text}"
    );
    // Nothing fills the plot: a line, not bars.
    assert!(!text.contains('█'), "{text}");
    let red = buf
        .content()
        .iter()
        .filter(|c| c.fg == ratatui::style::Color::Red && c.symbol() != " ")
        .count();
    assert!(red >= 1, "the dip under tau is drawn red");
    let yellow = buf
        .content()
        .iter()
        .filter(|c| c.fg == ratatui::style::Color::Yellow && c.symbol() != " ")
        .count();
    assert!(yellow > 20, "the tau line crosses the plot");
}

#[test]
fn teleop_pane() {
    let rec = TeleopState {
        device: "keyboard".into(),
        twist: [0.05, 0.0, 0.0, 0.0, 0.0, 0.0],
        gripper_open: false,
        recording: true,
        step: 37,
        subgoals: rubbish_rows().into_iter().map(|r| r.text).collect(),
        current: 2,
        marks: vec![12, 25],
        takeover: false,
    };
    insta::assert_snapshot!(
        "teleop_recording",
        draw(80, 11, |a, b| sadp_panes::teleop::render(&rec, a, b))
    );
    let idle = TeleopState {
        device: "gamepad: Xbox Wireless Controller".into(),
        gripper_open: true,
        ..TeleopState::default()
    };
    insta::assert_snapshot!(
        "teleop_idle",
        draw(80, 7, |a, b| sadp_panes::teleop::render(&idle, a, b))
    );
}

fn episodes() -> EpisodesState {
    let row = |id: &str, task: &str, frames, success, review: &str, queue: &str, source: &str| {
        EpisodeRow {
            id: id.into(),
            task: task.into(),
            frames,
            success,
            review: review.into(),
            queue: queue.into(),
            source: source.into(),
        }
    };
    EpisodesState {
        rows: vec![
            row(
                "1",
                "put_rubbish_in_bin",
                142,
                Some(true),
                "accepted",
                "queued",
                "policy",
            ),
            row(
                "2",
                "open_drawer",
                88,
                Some(false),
                "rejected",
                "",
                "policy",
            ),
            row(
                "3",
                "put_rubbish_in_bin",
                120,
                None,
                "unreviewed",
                "",
                "teleop",
            ),
        ],
        selected: 2,
        filter: String::new(),
        filter_editing: false,
    }
}

#[test]
fn episodes_pane() {
    let list = episodes();
    insta::assert_snapshot!(
        "episodes_list",
        draw(80, 6, |a, b| sadp_panes::episodes::render(&list, a, b))
    );
    let filtered = EpisodesState {
        filter: "teleop".into(),
        ..episodes()
    };
    assert_eq!(filtered.visible(), vec![2]);
    insta::assert_snapshot!(
        "episodes_filtered",
        draw(80, 5, |a, b| sadp_panes::episodes::render(&filtered, a, b))
    );
    let empty = EpisodesState::default();
    insta::assert_snapshot!(
        "episodes_empty",
        draw(80, 3, |a, b| sadp_panes::episodes::render(&empty, a, b))
    );
}

#[test]
fn annotation_pane() {
    let open = AnnotationState {
        operator: Vec::new(),
        episode: "#3 put_rubbish_in_bin".into(),
        n_frames: 40,
        segments: vec![
            SegmentRow {
                text: "grasp the rubbish".into(),
                first: 0,
                last: 9,
            },
            SegmentRow {
                text: "lift the rubbish".into(),
                first: 10,
                last: 19,
            },
            SegmentRow {
                text: "release it".into(),
                first: 20,
                last: 39,
            },
        ],
        selected: 1,
        cursor: 20,
        revision: "2".into(),
        dirty: true,
        review: "unreviewed".into(),
    };
    insta::assert_snapshot!(
        "annotation_open",
        draw(60, 10, |a, b| sadp_panes::annotation::render(&open, a, b))
    );
    let none = AnnotationState::default();
    insta::assert_snapshot!(
        "annotation_none",
        draw(60, 3, |a, b| sadp_panes::annotation::render(&none, a, b))
    );
}

#[test]
fn queue_pane() {
    let busy = QueueState {
        rows: vec![
            QueueRow {
                episode: "1".into(),
                task: "put_rubbish_in_bin".into(),
                state: "exported".into(),
            },
            QueueRow {
                episode: "3".into(),
                task: "put_rubbish_in_bin".into(),
                state: "training".into(),
            },
        ],
        bundles: vec![
            BundleRow {
                id: "1".into(),
                path: "policies/default".into(),
                deployed: true,
                corrected: None,
            },
            BundleRow {
                id: "2".into(),
                path: "policies/run-2".into(),
                deployed: false,
                corrected: Some(11),
            },
        ],
        selected_bundle: 1,
        last_export: Some("exports/20261213".into()),
        job: Some(Progress {
            label: "training epoch 3/10".into(),
            ratio: 0.3,
        }),
    };
    insta::assert_snapshot!(
        "queue_training",
        draw(70, 12, |a, b| sadp_panes::queue::render(&busy, a, b))
    );
    let empty = QueueState::default();
    insta::assert_snapshot!(
        "queue_empty",
        draw(70, 8, |a, b| sadp_panes::queue::render(&empty, a, b))
    );
}

#[test]
fn status_line() {
    let err = StatusState {
        message: Some((Level::Error, "robot sim: connection lost".into())),
        help: "s step · r run · space pause".into(),
        ..StatusState::default()
    };
    insta::assert_snapshot!(
        "status_error",
        draw(60, 2, |a, b| sadp_panes::status::render(&err, a, b))
    );
    let hint = StatusState {
        message: Some((Level::Info, "plan with 4 subgoals".into())),
        help: "a accept".into(),
        ..StatusState::default()
    };
    insta::assert_snapshot!(
        "status_info",
        draw(60, 2, |a, b| sadp_panes::status::render(&hint, a, b))
    );
}

#[test]
fn whole_screen_on_each_tab() {
    let mut state = ScreenState {
        plan: PlanState {
            instruction: "put the rubbish in the bin".into(),
            rows: rubbish_rows(),
            accepted: true,
            active: Some(2),
            ..PlanState::default()
        },
        rollout: rollout_state(),
        episodes: episodes(),
        perception: perception_with_picks(),
        ..ScreenState::default()
    };
    state.task.examples = known_tasks();
    state.status.help = "s step · r run".into();
    for screen in [
        Screen::Plan,
        Screen::Rollout,
        Screen::Episodes,
        Screen::Perception,
    ] {
        state.screen = screen;
        let text = draw(100, 24, |a, b| sadp_panes::screen::render(&state, a, b));
        insta::assert_snapshot!(format!("screen_{}", screen.title().to_lowercase()), text);
    }
}

fn known_tasks() -> Vec<String> {
    sadp_core::TaskId::ALL
        .iter()
        .map(|t| t.instruction().to_owned())
        .collect()
}

#[test]
fn the_plan_screen_lists_all_nine_known_tasks() {
    let mut state = ScreenState::default();
    state.task.examples = known_tasks();
    assert_eq!(state.task.examples.len(), 9);
    for (w, h) in [(100, 30), (80, 30), (160, 30)] {
        let text = draw(w, h, |a, b| sadp_panes::screen::render(&state, a, b));
        for task in &state.task.examples {
            assert!(
                text.contains(task.as_str()),
                "{w}×{h}: {task:?} missing:\n{text}"
            );
        }
        assert!(text.contains("Known tasks (9"), "{text}");
        assert!(
            text.contains("Plan (none yet)"),
            "the plan pane keeps its place: {text}"
        );
    }
    let text = draw(100, 30, |a, b| sadp_panes::screen::render(&state, a, b));
    insta::assert_snapshot!("plan_known_tasks", text);
}

fn cluster(index: usize, centroid: [f32; 3], size: [f32; 3], points: usize) -> ClusterRow {
    ClusterRow {
        index,
        centroid,
        size,
        points,
    }
}

fn perception_with_picks() -> PerceptionState {
    PerceptionState {
        camera: CameraLine::Camera("serial 135622070412, 640×480, frame at 12.30 s".into()),
        clusters: vec![
            cluster(0, [0.512, 0.183, 0.061], [0.16, 0.16, 0.12], 2841),
            cluster(1, [0.398, -0.102, 0.021], [0.05, 0.04, 0.04], 612),
            cluster(2, [0.655, -0.250, 0.015], [0.03, 0.03, 0.03], 95),
        ],
        selected: 1,
        targets: vec![
            TargetRow {
                object: "rubbish".into(),
                pick: TargetPick::Unpicked,
            },
            TargetRow {
                object: "bin".into(),
                pick: TargetPick::Cluster(0),
            },
        ],
        target: 0,
    }
}

#[test]
fn perception_pane() {
    let picking = perception_with_picks();
    insta::assert_snapshot!(
        "perception_picking",
        draw(80, 10, |a, b| sadp_panes::perception::render(
            &picking, a, b
        ))
    );
    let lost = PerceptionState {
        targets: vec![
            TargetRow {
                object: "rubbish".into(),
                pick: TargetPick::Cluster(1),
            },
            TargetRow {
                object: "bin".into(),
                pick: TargetPick::Lost,
            },
        ],
        target: 1,
        selected: 0,
        ..perception_with_picks()
    };
    let text = draw(80, 10, |a, b| sadp_panes::perception::render(&lost, a, b));
    assert!(text.contains("bin = LOST"), "{text}");
    insta::assert_snapshot!("perception_lost", text);
    let failed = PerceptionState {
        camera: CameraLine::Failed(
            "the newest frame is 0.93 s old (limit 0.50 s): camera dropped frames or stopped"
                .into(),
        ),
        clusters: vec![],
        ..perception_with_picks()
    };
    insta::assert_snapshot!(
        "perception_failed",
        draw(80, 8, |a, b| sadp_panes::perception::render(&failed, a, b))
    );
    let sim = PerceptionState {
        camera: CameraLine::NoCamera(
            "--robot sim takes its target points from the simulator's scene; a camera pipeline \
             runs with --robot ur5e and SADP_UR_POINTS=replay:FILE or realsense[:SERIAL]"
                .into(),
        ),
        ..PerceptionState::default()
    };
    let text = draw(80, 6, |a, b| sadp_panes::perception::render(&sim, a, b));
    assert!(text.contains("no camera pipeline"), "{text}");
    insta::assert_snapshot!("perception_no_camera", text);
}

fn event_log() -> sadp_panes::event_log::EventLog {
    let mut log = sadp_panes::event_log::EventLog::with_capacity(6);
    log.push("16:20:01", Level::Info, "dropped first");
    log.push(
        "16:20:02",
        Level::Info,
        "plan with 4 subgoals: review, edit, then accept (a)",
    );
    log.push(
        "16:20:05",
        Level::Info,
        "ur5e reset to put_rubbish_in_bin seed 0, recording",
    );
    log.push(
        "16:20:09",
        Level::Error,
        "step 22: applying the action: ur5e: link: no RTDE state for 612 ms (late threshold \
         500 ms): the controller stopped answering; R recovers once it is back",
    );
    log.push(
        "16:20:09",
        Level::Info,
        "stopped by an error after 22 steps",
    );
    log.push(
        "16:20:12",
        Level::Warn,
        "E-STOP: arm stopped; R recovers, then x resets",
    );
    log.push(
        "16:20:15",
        Level::Info,
        "recover: ur5e recovered: ready (nothing moved; x resets)",
    );
    log
}

#[test]
fn event_log_view() {
    use sadp_panes::event_log::{LogView, render};
    let log = event_log();
    let newest = LogView {
        open: true,
        ..LogView::default()
    };
    insta::assert_snapshot!(
        "event_log_newest",
        draw(64, 12, |a, b| render(&log, &newest, a, b))
    );
    // Scrolled up three messages; a short view cuts the oldest one in it at its top.
    let back = LogView { back: 3, ..newest };
    insta::assert_snapshot!(
        "event_log_scrolled",
        draw(64, 6, |a, b| render(&log, &back, a, b))
    );
    let errors = LogView {
        errors_only: true,
        ..newest
    };
    insta::assert_snapshot!(
        "event_log_errors_only",
        draw(64, 8, |a, b| render(&log, &errors, a, b))
    );
    // Home: the oldest kept message at the top, the view filled downwards.
    let home = LogView { back: 99, ..newest };
    insta::assert_snapshot!(
        "event_log_oldest",
        draw(64, 8, |a, b| render(&log, &home, a, b))
    );
    let empty = sadp_panes::event_log::EventLog::default();
    insta::assert_snapshot!(
        "event_log_empty",
        draw(40, 4, |a, b| render(&empty, &errors, a, b))
    );
}

#[test]
fn status_line_hints_at_the_event_log() {
    let state = StatusState {
        message: Some((
            Level::Info,
            "recover: ur5e recovered: ready (nothing moved; x resets) and a long tail".into(),
        )),
        help: "s step".into(),
        log_hint: "l log: 6 more, 1 error(s)".into(),
    };
    insta::assert_snapshot!(
        "status_log_hint",
        draw(60, 2, |a, b| sadp_panes::status::render(&state, a, b))
    );
}

#[test]
fn the_log_opens_over_any_screen() {
    let mut state = ScreenState {
        screen: Screen::Rollout,
        rollout: rollout_state(),
        log: event_log(),
        ..ScreenState::default()
    };
    state.log_view.open = true;
    state.status.help = "↑ log_up · ↓ log_down · e log_errors_only · esc close_log".into();
    insta::assert_snapshot!(
        "screen_log_open",
        draw(80, 14, |a, b| sadp_panes::screen::render(&state, a, b))
    );
}

/// Scrolled to the oldest message (`max_back`), the view is the one any further scroll would
/// show, and one message down moves it: no key press that changes nothing.
#[test]
fn the_log_scrolls_up_to_the_oldest_message_and_no_further() {
    use sadp_panes::event_log::{LogView, max_back, render};
    let log = event_log();
    for (w, h) in [(64, 8), (64, 12), (40, 6), (100, 30)] {
        let area = Rect::new(0, 0, w, h);
        let max = max_back(&log, false, area);
        let at = |back| {
            let view = LogView {
                open: true,
                back,
                ..LogView::default()
            };
            let text = draw(w, h, |a, b| render(&log, &view, a, b));
            // The title says how far back the view is; compare the messages.
            text.lines().skip(1).collect::<Vec<_>>().join("\n")
        };
        assert_eq!(at(max), at(99), "{w}x{h}: max_back {max} shows the oldest");
        if max > 0 {
            assert_ne!(at(max - 1), at(max), "{w}x{h}: one down from the top moves");
        } else {
            assert_eq!(at(0), at(99), "{w}x{h}: everything fits");
        }
    }
}

#[test]
fn a_takeover_shows_on_the_rollout_pane_and_in_the_teleop_title() {
    // 20 policy steps, 10 the operator drove (no score), 10 policy steps again.
    let mut state = rollout_state();
    state.scores = (0..40)
        .map(|i| ScoreSample {
            p_t: (!(20..30).contains(&i)).then_some(0.9),
            subgoal: usize::from(i >= 30),
            switched: i == 29,
            operator: (20..30).contains(&i),
        })
        .collect();
    state.operator_since = Some(20);
    let pane = draw(80, 14, |a, b| sadp_panes::rollout::render(&state, a, b));
    assert!(
        pane.contains("OPERATOR has the arm since step 20"),
        "{pane}"
    );
    let band = pane
        .lines()
        .find(|l| l.contains("sg"))
        .unwrap_or_else(|| panic!("a band row in\n{pane}"));
    // Two steps a column: the operator's 10 steps are 5 marked columns.
    let marks = band.matches(sadp_panes::rollout::OPERATOR_MARK).count();
    assert_eq!(marks, 5, "{band}");

    let teleop = TeleopState {
        recording: true,
        takeover: true,
        ..TeleopState::default()
    };
    let pane = draw(100, 11, |a, b| sadp_panes::teleop::render(&teleop, a, b));
    assert!(pane.contains("TAKEOVER"), "{pane}");
}
