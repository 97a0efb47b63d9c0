//! The rollout pane: step / run / pause / reset / e-stop, force or hold the subgoal switch, and
//! the live continuation score p_t drawn against the threshold tau.

use ratatui::buffer::Buffer;
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::style::{Color, Modifier, Style};
use ratatui::text::Line;
use ratatui::widgets::{Block, Paragraph, Widget};

use crate::text::clip;

/// Where the rollout stands.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum RunMode {
    /// Nothing has run since the last reset.
    #[default]
    Idle,
    /// Stepping by hand (one control step per key press).
    Paused,
    /// Running continuously.
    Running,
    /// The operator pressed the e-stop; needs a reset.
    EStopped,
    /// The last subgoal finished (or the step limit was reached).
    Done,
}

impl RunMode {
    /// Label shown to the operator.
    pub fn label(self) -> &'static str {
        match self {
            Self::Idle => "idle",
            Self::Paused => "paused",
            Self::Running => "running",
            Self::EStopped => "E-STOPPED",
            Self::Done => "done",
        }
    }
}

/// The operator's control over the subgoal switcher: whether it may advance on its own. (How it
/// decides to advance, predicted p_t < tau or an oracle, is `sadp_policy::SwitchMode`.)
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum SwitchControl {
    /// Advance when p_t < tau.
    #[default]
    Auto,
    /// Hold the current subgoal whatever p_t says.
    Hold,
}

/// Which policy drives the robot, as the pane shows it.
#[derive(Debug, Clone, Default, PartialEq)]
pub enum PolicyLine {
    /// Loading in the background.
    #[default]
    Loading,
    /// Loaded: bundle id and variant.
    Loaded(String),
    /// No policy: the reason, and what the operator can do instead.
    Missing(String),
}

/// What the rollout pane shows.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RolloutState {
    pub robot: String,
    pub policy: PolicyLine,
    pub mode: RunMode,
    pub switch: SwitchControl,
    pub step: u32,
    pub max_steps: u32,
    /// Recent p_t values, oldest first (only the newest that fit are drawn).
    pub p_history: Vec<f32>,
    pub tau: f32,
    /// Active subgoal: (index, text) and the number of subgoals.
    pub active: Option<(usize, String)>,
    pub n_subgoals: usize,
    /// Last action: xyz, quaternion xyzw, gripper.
    pub last_action: Option<[f32; 8]>,
    /// Last step latency in milliseconds.
    pub latency_ms: Option<f64>,
    /// Episode being recorded (file name), if any.
    pub recording: Option<String>,
    /// The robot's judge's verdict on the task when the last run ended (true: achieved; None:
    /// no judge, or nothing ran yet).
    pub judged: Option<bool>,
}

/// Draws the rollout pane.
pub fn render(state: &RolloutState, area: Rect, buf: &mut Buffer) {
    let block = Block::bordered().title(format!(" Rollout [{}] ", state.mode.label()));
    let inner = block.inner(area);
    block.render(area, buf);
    let [info, chart, action] = Layout::vertical([
        Constraint::Length(4),
        Constraint::Min(3),
        Constraint::Length(1),
    ])
    .areas(inner);
    render_info(state, info, buf);
    render_chart(&state.p_history, state.tau, chart, buf);
    let action_line = match &state.last_action {
        Some(a) => format!(
            "action: xyz ({:+.3}, {:+.3}, {:+.3})  q ({:+.2}, {:+.2}, {:+.2}, {:+.2})  grip {:.2}",
            a[0], a[1], a[2], a[3], a[4], a[5], a[6], a[7]
        ),
        None => "action: —".to_owned(),
    };
    Paragraph::new(Line::from(clip(&action_line, action.width as usize))).render(action, buf);
}

fn render_info(state: &RolloutState, area: Rect, buf: &mut Buffer) {
    let policy = match &state.policy {
        PolicyLine::Loading => "policy: loading…".to_owned(),
        PolicyLine::Loaded(name) => format!("policy: {name}"),
        PolicyLine::Missing(why) => format!("policy: NOT LOADED — {why}"),
    };
    let subgoal = match &state.active {
        Some((i, text)) => format!("subgoal {}/{}: {text}", i + 1, state.n_subgoals),
        None if state.n_subgoals == 0 => "subgoal: no plan accepted".to_owned(),
        None => format!(
            "subgoal: all {} done · {}",
            state.n_subgoals,
            match state.judged {
                Some(true) => "judged: task achieved",
                Some(false) => "judged: task NOT achieved",
                None => "not judged",
            }
        ),
    };
    let p_now = state
        .p_history
        .last()
        .map_or("—".to_owned(), |p| format!("{p:.3}"));
    let latency = state
        .latency_ms
        .map_or("—".to_owned(), |ms| format!("{ms:.1} ms"));
    let switch = match state.switch {
        SwitchControl::Auto => "auto",
        SwitchControl::Hold => "HOLD",
    };
    let rec = state
        .recording
        .as_deref()
        .map_or("not recording".to_owned(), |f| format!("rec {f}"));
    let w = area.width as usize;
    let lines = vec![
        Line::from(clip(&format!("robot: {}   {policy}", state.robot), w)),
        Line::from(clip(&subgoal, w)).style(Style::default().add_modifier(Modifier::BOLD)),
        Line::from(clip(
            &format!(
                "step {}/{}   p_t {p_now}   tau {:.2}   switch {switch}   latency {latency}",
                state.step, state.max_steps, state.tau
            ),
            w,
        )),
        Line::from(clip(&rec, w)),
    ];
    Paragraph::new(lines).render(area, buf);
}

const BARS: [&str; 9] = [" ", "▁", "▂", "▃", "▄", "▅", "▆", "▇", "█"];

/// A bar chart of p_t in [0, 1] (newest on the right) with the tau threshold drawn as a dashed
/// row; bars under tau are drawn in the warning colour.
fn render_chart(history: &[f32], tau: f32, area: Rect, buf: &mut Buffer) {
    if area.width < 8 || area.height < 2 {
        return;
    }
    let label_w = 5u16;
    let plot = Rect {
        x: area.x + label_w,
        width: area.width - label_w,
        ..area
    };
    buf.set_string(area.x, area.y, "1.0", Style::default());
    buf.set_string(area.x, area.bottom() - 1, "0.0", Style::default());
    let h = plot.height as f32;
    let tau = tau.clamp(0.0, 1.0);
    // Row whose band contains tau (row 0 is the top).
    let tau_row = ((1.0 - tau) * h).floor().min(h - 1.0) as u16;
    buf.set_string(
        area.x,
        plot.y + tau_row,
        "tau",
        Style::default().fg(Color::Yellow),
    );
    let n = plot.width as usize;
    let shown = &history[history.len().saturating_sub(n)..];
    for col in 0..n {
        let x = plot.x + col as u16;
        let value = shown.get(col).copied().filter(|v| v.is_finite());
        let eighths = value.map_or(0, |v| (v.clamp(0.0, 1.0) * h * 8.0).round() as u32);
        let style = match value {
            Some(v) if v < tau => Style::default().fg(Color::Red),
            _ => Style::default().fg(Color::Green),
        };
        for row in 0..plot.height {
            let y = plot.y + row;
            // Eighths of this cell filled, counting from the bottom of the plot.
            let below = (plot.height - 1 - row) as u32 * 8;
            let fill = eighths.saturating_sub(below).min(8) as usize;
            let cell = &mut buf[(x, y)];
            if fill > 0 {
                cell.set_symbol(BARS[fill]).set_style(style);
            } else if row == tau_row {
                cell.set_symbol("┄")
                    .set_style(Style::default().fg(Color::Yellow));
            } else {
                cell.set_symbol(" ");
            }
        }
    }
}
