//! The rollout pane: step / run / pause / reset / e-stop, force or hold the subgoal switch, and
//! the live continuation score p_t drawn as a line against the threshold tau, with the switch
//! points marked and the active subgoal of every step as bands under it.

use ratatui::buffer::Buffer;
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::style::{Color, Modifier, Style};
use ratatui::text::Line;
use ratatui::widgets::{Block, Paragraph, Widget};

use crate::score_chart::{
    DotColumn, ScorePlot, TAU_COLOR, band_style, render_bands, render_plot, tau_cell_row,
};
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

/// One control step as the score chart shows it.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ScoreSample {
    /// The continuation score of the step (None: no policy scored it).
    pub p_t: Option<f32>,
    /// The subgoal (0-based) active when the step was computed.
    pub subgoal: usize,
    /// Whether the switcher ended that subgoal on this step.
    pub switched: bool,
    /// Whether the operator drove the step (a takeover's intervention span).
    pub operator: bool,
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
    /// Recent steps, oldest first (only the newest that fit are drawn: two per column).
    pub scores: Vec<ScoreSample>,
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
    /// The operator has taken over the episode, after this many steps (None: the policy's).
    pub operator_since: Option<u32>,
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
    render_chart(state, chart, buf);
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
        .scores
        .iter()
        .rev()
        .find_map(|s| s.p_t)
        .map_or("—".to_owned(), |p| format!("{p:.3}"));
    let latency = state
        .latency_ms
        .map_or("—".to_owned(), |ms| format!("{ms:.1} ms"));
    let switch = match state.switch {
        SwitchControl::Auto => "auto",
        SwitchControl::Hold => "HOLD",
    };
    let mut rec = state
        .recording
        .as_deref()
        .map_or("not recording".to_owned(), |f| format!("rec {f}"));
    if let Some(step) = state.operator_since {
        rec = format!("OPERATOR has the arm since step {step} (Teleop: o hands back)   {rec}");
    }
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

/// The band-row mark of a step the operator drove (a takeover).
pub const OPERATOR_MARK: &str = "▒";

/// Gutter width of the chart's labels (`1.0`, `tau`, `0.0`, `sg`).
const GUTTER: u16 = 5;

/// p_t of the newest steps as a braille line (two steps per column, newest on the right once
/// the plot is full) against the tau line, `×` where the switcher ended a subgoal, and the
/// active subgoal's band under each column. Dots under tau are drawn in the warning colour.
fn render_chart(state: &RolloutState, area: Rect, buf: &mut Buffer) {
    if area.width < GUTTER + 3 || area.height < 3 {
        return;
    }
    let plot = Rect {
        x: area.x + GUTTER,
        width: area.width - GUTTER,
        height: area.height - 1,
        ..area
    };
    let band_y = area.bottom() - 1;
    let n = usize::from(plot.width) * 2;
    let shown = &state.scores[state.scores.len().saturating_sub(n)..];
    let columns: Vec<Option<DotColumn>> = shown
        .iter()
        .map(|s| s.p_t.and_then(|p| DotColumn::of([p])))
        .collect();
    let switches: Vec<u16> = shown
        .iter()
        .enumerate()
        .filter(|(_, s)| s.switched)
        .map(|(i, _)| (i / 2) as u16)
        .collect();
    let tau = state.tau.clamp(0.0, 1.0);
    let chart = ScorePlot {
        columns: &columns,
        tau,
        switches: &switches,
        tau_span: plot.width,
        line: Color::Green,
    };
    render_plot(&chart, plot, buf);
    let bands: Vec<Option<usize>> = (0..usize::from(plot.width))
        .map(|c| shown.get(2 * c).map(|s| s.subgoal))
        .collect();
    render_bands(&bands, plot.x, band_y, &|_| String::new(), &band_style, buf);
    // Intervention spans: the columns the operator drove read `op` shading in the band row.
    for c in 0..usize::from(plot.width) {
        if shown[(2 * c).min(shown.len())..(2 * c + 2).min(shown.len())]
            .iter()
            .any(|s| s.operator)
        {
            buf[(plot.x + c as u16, band_y)]
                .set_symbol(OPERATOR_MARK)
                .set_style(Style::default().fg(Color::White).bg(Color::Red));
        }
    }
    let dim = Style::default().fg(Color::DarkGray);
    buf.set_string(area.x, plot.y, "1.0", dim);
    buf.set_string(area.x, plot.bottom() - 1, "0.0", dim);
    buf.set_string(
        area.x,
        plot.y + tau_cell_row(tau, plot.height),
        "tau",
        Style::default().fg(TAU_COLOR),
    );
    buf.set_string(area.x, band_y, "sg", dim);
}
