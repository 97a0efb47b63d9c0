//! Snapshot tests of every pane in its key states, drawn at a fixed size into a ratatui buffer
//! and compared as text (gitui style). Review changes with `cargo insta review` or by reading
//! the `.snap` files.

use ratatui::buffer::Buffer;
use ratatui::layout::Rect;

use sadp_panes::annotation::{AnnotationState, SegmentRow};
use sadp_panes::episodes::{EpisodeRow, EpisodesState};
use sadp_panes::plan::{PlanRow, PlanState};
use sadp_panes::queue::{BundleRow, Progress, QueueRow, QueueState};
use sadp_panes::rollout::{PolicyLine, RolloutState, RunMode, SwitchControl};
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
        p_history: (0..60)
            .map(|i| {
                if i % 20 == 19 {
                    0.05
                } else {
                    0.95 - (i % 20) as f32 * 0.04
                }
            })
            .collect(),
        tau: 0.2,
        active: Some((2, "move the rubbish above the bin".into())),
        n_subgoals: 4,
        last_action: Some([0.412, -0.105, 0.300, 0.0, 1.0, 0.0, 0.0, 0.0]),
        latency_ms: Some(23.4),
        recording: Some("20261213T034000Z-put_rubbish_in_bin-s0.mcap".into()),
        judged: None,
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
        p_history: vec![],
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
fn rollout_chart_marks_scores_below_tau() {
    // One bar per value on the right; a value under tau is drawn red, tau is a dashed row.
    let state = RolloutState {
        p_history: vec![1.0, 0.1],
        tau: 0.5,
        ..RolloutState::default()
    };
    let area = Rect::new(0, 0, 40, 12);
    let mut buf = Buffer::empty(area);
    sadp_panes::rollout::render(&state, area, &mut buf);
    let text = buffer_to_text(&buf);
    assert!(text.contains("tau"), "{text}");
    assert!(text.contains('┄'), "{text}");
    let red = buf
        .content()
        .iter()
        .filter(|c| c.fg == ratatui::style::Color::Red && c.symbol() != " ")
        .count();
    assert!(red >= 1, "the 0.1 bar is under tau and must be red");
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
            },
            BundleRow {
                id: "2".into(),
                path: "policies/run-2".into(),
                deployed: false,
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
    };
    insta::assert_snapshot!(
        "status_error",
        draw(60, 2, |a, b| sadp_panes::status::render(&err, a, b))
    );
    let hint = StatusState {
        message: Some((Level::Info, "plan with 4 subgoals".into())),
        help: "a accept".into(),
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
        ..ScreenState::default()
    };
    state.status.help = "s step · r run".into();
    for screen in [Screen::Plan, Screen::Rollout, Screen::Episodes] {
        state.screen = screen;
        let text = draw(100, 24, |a, b| sadp_panes::screen::render(&state, a, b));
        insta::assert_snapshot!(format!("screen_{}", screen.title().to_lowercase()), text);
    }
}
