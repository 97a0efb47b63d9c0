//! The whole screen: a tab bar, the current tab's panes and the status line.

use ratatui::buffer::Buffer;
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::style::{Modifier, Style};
use ratatui::text::{Line, Span};
use ratatui::widgets::Widget;

use crate::annotation::AnnotationState;
use crate::episodes::EpisodesState;
use crate::event_log::{EventLog, LogView};
use crate::perception::PerceptionState;
use crate::plan::PlanState;
use crate::queue::QueueState;
use crate::rollout::RolloutState;
use crate::status::StatusState;
use crate::task::TaskState;
use crate::teleop::TeleopState;
use crate::timeline::TimelineState;

/// The tabs of the workstation, in order.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum Screen {
    /// Task entry and plan review.
    #[default]
    Plan,
    /// Rollout (with the plan beside it).
    Rollout,
    Teleop,
    Episodes,
    Annotate,
    Queue,
    /// The camera's clusters and the operator's pick of the target objects.
    Perception,
}

impl Screen {
    pub const ALL: [Screen; 7] = [
        Self::Plan,
        Self::Rollout,
        Self::Teleop,
        Self::Episodes,
        Self::Annotate,
        Self::Queue,
        Self::Perception,
    ];

    /// Tab title.
    pub fn title(self) -> &'static str {
        match self {
            Self::Plan => "Plan",
            Self::Rollout => "Rollout",
            Self::Teleop => "Teleop",
            Self::Episodes => "Episodes",
            Self::Annotate => "Annotate",
            Self::Queue => "Queue",
            Self::Perception => "Perception",
        }
    }
}

/// Everything the screen shows: one state per pane.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ScreenState {
    pub screen: Screen,
    pub task: TaskState,
    pub plan: PlanState,
    pub rollout: RolloutState,
    pub teleop: TeleopState,
    pub episodes: EpisodesState,
    pub annotation: AnnotationState,
    /// The open episode's timeline (bands, labels, p_t against tau), under the annotation pane.
    pub timeline: Option<TimelineState>,
    pub queue: QueueState,
    pub perception: PerceptionState,
    pub status: StatusState,
    /// Every message so far (bounded), and whether its view is open over the current screen.
    pub log: EventLog,
    pub log_view: LogView,
}

/// The tab bar, the body (a tab's panes, or the event log) and the status line of `area`.
fn layout(area: Rect) -> [Rect; 3] {
    Layout::vertical([
        Constraint::Length(1),
        Constraint::Min(3),
        Constraint::Length(2),
    ])
    .areas(area)
}

/// How far the event log can scroll up on a screen of `area` (see [`crate::event_log::max_back`]).
pub fn log_max_back(state: &ScreenState, area: Rect) -> usize {
    let [_, body, _] = layout(area);
    crate::event_log::max_back(&state.log, state.log_view.errors_only, body)
}

/// Draws the whole screen.
pub fn render(state: &ScreenState, area: Rect, buf: &mut Buffer) {
    let [tabs, body, status] = layout(area);
    render_tabs(state.screen, tabs, buf);
    if state.log_view.open {
        crate::event_log::render(&state.log, &state.log_view, body, buf);
        crate::status::render(&state.status, status, buf);
        return;
    }
    match state.screen {
        Screen::Plan => {
            let task_h = crate::task::height(&state.task, body.width);
            let [task, plan] =
                Layout::vertical([Constraint::Length(task_h), Constraint::Min(3)]).areas(body);
            crate::task::render(&state.task, task, buf);
            crate::plan::render(&state.plan, plan, buf);
        }
        Screen::Rollout => {
            let [rollout, plan] =
                Layout::horizontal([Constraint::Percentage(62), Constraint::Percentage(38)])
                    .areas(body);
            crate::rollout::render(&state.rollout, rollout, buf);
            crate::plan::render(&state.plan, plan, buf);
        }
        Screen::Teleop => crate::teleop::render(&state.teleop, body, buf),
        Screen::Episodes => crate::episodes::render(&state.episodes, body, buf),
        Screen::Annotate => match &state.timeline {
            // The timeline needs 8 rows for its p_t curve; the segment table keeps the rest.
            Some(timeline) if body.height >= 20 => {
                let [table, strip] =
                    Layout::vertical([Constraint::Min(8), Constraint::Length(12)]).areas(body);
                crate::annotation::render(&state.annotation, table, buf);
                let block = ratatui::widgets::Block::bordered().title(" Timeline ");
                let inner = block.inner(strip);
                block.render(strip, buf);
                crate::timeline::render(timeline, inner, buf);
            }
            _ => crate::annotation::render(&state.annotation, body, buf),
        },
        Screen::Queue => crate::queue::render(&state.queue, body, buf),
        Screen::Perception => crate::perception::render(&state.perception, body, buf),
    }
    crate::status::render(&state.status, status, buf);
}

fn render_tabs(current: Screen, area: Rect, buf: &mut Buffer) {
    let mut spans = vec![Span::raw("sadp ")];
    for (i, s) in Screen::ALL.iter().enumerate() {
        let label = format!(" {}:{} ", i + 1, s.title());
        spans.push(if *s == current {
            Span::styled(label, Style::default().add_modifier(Modifier::REVERSED))
        } else {
            Span::raw(label)
        });
    }
    Line::from(spans).render(area, buf);
}
