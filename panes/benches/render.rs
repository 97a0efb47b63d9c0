//! Rendering budget (DESIGN.md §6: a frame renders in ≤ 1 ms): the rollout pane, and the whole
//! rollout screen, with a full p_t history, into a 120×40 buffer; the event log open over the
//! screen with 1000 messages.

use criterion::{Criterion, criterion_group, criterion_main};
use ratatui::buffer::Buffer;
use ratatui::layout::Rect;

use sadp_panes::plan::{PlanRow, PlanState};
use sadp_panes::rollout::{PolicyLine, RolloutState, RunMode, ScoreSample};
use sadp_panes::{Screen, ScreenState};

fn state() -> RolloutState {
    RolloutState {
        robot: "sim".into(),
        policy: PolicyLine::Loaded("policies/default".into()),
        mode: RunMode::Running,
        step: 400,
        max_steps: 1000,
        scores: (0..512)
            .map(|i| ScoreSample {
                p_t: Some(((i % 37) as f32 / 37.0).clamp(0.0, 1.0)),
                subgoal: i / 128,
                switched: i % 128 == 127,
                // One takeover span among the policy's steps.
                operator: (200..240).contains(&i),
            })
            .collect(),
        tau: 0.2,
        active: Some((1, "lift the rubbish to a safe height".into())),
        n_subgoals: 4,
        last_action: Some([0.4, 0.1, 0.3, 0.0, 1.0, 0.0, 0.0, 1.0]),
        latency_ms: Some(21.0),
        recording: Some("episode.mcap".into()),
        ..RolloutState::default()
    }
}

fn bench(c: &mut Criterion) {
    let area = Rect::new(0, 0, 120, 40);
    let mut buf = Buffer::empty(area);
    let rollout = state();
    c.bench_function("rollout_pane_120x40", |b| {
        b.iter(|| {
            buf.reset();
            sadp_panes::rollout::render(std::hint::black_box(&rollout), area, &mut buf);
        })
    });
    let screen = ScreenState {
        screen: Screen::Rollout,
        rollout: state(),
        plan: PlanState {
            rows: (0..6)
                .map(|i| PlanRow {
                    text: format!("subgoal number {i}"),
                    primitive: "grasp".into(),
                    target: "rubbish".into(),
                })
                .collect(),
            active: Some(1),
            accepted: true,
            ..PlanState::default()
        },
        ..ScreenState::default()
    };
    c.bench_function("rollout_screen_120x40", |b| {
        b.iter(|| {
            buf.reset();
            sadp_panes::screen::render(std::hint::black_box(&screen), area, &mut buf);
        })
    });
    // The event log open over the screen: a full log (1000 messages, every fifth a long error
    // that wraps over several lines), scrolled half-way, and its scroll limit.
    let mut log_screen = ScreenState::default();
    for i in 0..sadp_panes::event_log::CAPACITY {
        let (level, text) = if i % 5 == 0 {
            (
                sadp_panes::status::Level::Error,
                format!(
                    "step {i}: applying the action: ur5e: link: no RTDE state for 612 ms (late \
                     threshold 500 ms): reading the RTDE state: Connection reset by peer (os \
                     error 104); R recovers once the controller answers again"
                ),
            )
        } else {
            (sadp_panes::status::Level::Info, format!("message {i}"))
        };
        log_screen.log.push("16:20:31", level, text);
    }
    log_screen.log_view.open = true;
    log_screen.log_view.back = 500;
    c.bench_function("event_log_1000_screen_120x40", |b| {
        b.iter(|| {
            buf.reset();
            sadp_panes::screen::render(std::hint::black_box(&log_screen), area, &mut buf);
        })
    });
    c.bench_function("event_log_1000_max_back_120x40", |b| {
        b.iter(|| sadp_panes::screen::log_max_back(std::hint::black_box(&log_screen), area))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
