//! Teleoperation: drive the TCP with keyboard or gamepad, toggle the gripper, and mark the end of
//! each subgoal with a button. The recording becomes a demonstration whose labels are the marks.

use ratatui::buffer::Buffer;
use ratatui::layout::Rect;
use ratatui::style::{Modifier, Style};
use ratatui::text::Line;
use ratatui::widgets::{Block, Paragraph, Widget};

use crate::text::clip;

/// What the teleop pane shows.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TeleopState {
    /// Input device (`keyboard`, a gamepad name).
    pub device: String,
    /// Last commanded twist: linear xyz (m/s), angular xyz (rad/s).
    pub twist: [f32; 6],
    pub gripper_open: bool,
    /// Whether a demonstration is being recorded.
    pub recording: bool,
    pub step: u32,
    /// Subgoal texts of the accepted plan and the one being demonstrated.
    pub subgoals: Vec<String>,
    pub current: usize,
    /// Frames the operator marked as subgoal ends.
    pub marks: Vec<u32>,
    /// The operator has taken over a policy episode (the same file; `o` hands it back).
    pub takeover: bool,
}

/// Draws the teleop pane.
pub fn render(state: &TeleopState, area: Rect, buf: &mut Buffer) {
    let title = if state.takeover {
        " Teleop [TAKEOVER: operator drives the policy's episode — o hands back] "
    } else if state.recording {
        " Teleop [recording demonstration] "
    } else {
        " Teleop "
    };
    let block = Block::bordered().title(title);
    let inner = block.inner(area);
    block.render(area, buf);
    let w = inner.width as usize;
    let t = state.twist;
    let mut lines = vec![
        Line::from(clip(
            &format!(
                "device: {}   gripper: {}   step {}",
                state.device,
                if state.gripper_open { "open" } else { "closed" },
                state.step
            ),
            w,
        )),
        Line::from(clip(
            &format!(
                "twist: v ({:+.2}, {:+.2}, {:+.2}) m/s  w ({:+.2}, {:+.2}, {:+.2}) rad/s",
                t[0], t[1], t[2], t[3], t[4], t[5]
            ),
            w,
        )),
        Line::from(clip(
            &format!(
                "marks (subgoal ends): {}",
                if state.marks.is_empty() {
                    "none".to_owned()
                } else {
                    state
                        .marks
                        .iter()
                        .map(u32::to_string)
                        .collect::<Vec<_>>()
                        .join(", ")
                }
            ),
            w,
        )),
        Line::from(""),
    ];
    for (i, s) in state.subgoals.iter().enumerate() {
        let (mark, style) = if i < state.marks.len() {
            ("✓", Style::default().add_modifier(Modifier::DIM))
        } else if i == state.current {
            ("▶", Style::default().add_modifier(Modifier::BOLD))
        } else {
            (" ", Style::default())
        };
        lines.push(Line::from(clip(&format!("{mark} {}. {s}", i + 1), w)).style(style));
    }
    if state.subgoals.is_empty() {
        lines.push(Line::from(
            "No plan accepted: marks will be labelled \"segment N\".",
        ));
    }
    Paragraph::new(lines).render(inner, buf);
}
