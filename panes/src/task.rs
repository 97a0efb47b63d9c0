//! Task entry: the operator types an instruction and asks the planner for a plan.

use ratatui::buffer::Buffer;
use ratatui::layout::Rect;
use ratatui::style::{Modifier, Style};
use ratatui::text::{Line, Span};
use ratatui::widgets::{Block, Paragraph, Widget, Wrap};

/// What the task-entry pane shows.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TaskState {
    /// The instruction being typed.
    pub input: String,
    /// Whether keystrokes go into the input (edit mode).
    pub editing: bool,
    /// Planner name (`builtin`, `llm gpt-4o @ …`).
    pub planner: String,
    /// True while the planner works in the background.
    pub planning: bool,
    /// Instructions the built-in planner understands (shown as hints).
    pub examples: Vec<String>,
}

/// Draws the task-entry pane.
pub fn render(state: &TaskState, area: Rect, buf: &mut Buffer) {
    let block = Block::bordered().title(" Task ");
    let inner = block.inner(area);
    block.render(area, buf);
    let cursor = if state.editing { "▏" } else { "" };
    let input_style = if state.editing {
        Style::default().add_modifier(Modifier::BOLD)
    } else {
        Style::default()
    };
    let mut lines = vec![
        Line::from(vec![
            Span::raw("Instruction: "),
            Span::styled(format!("{}{cursor}", state.input), input_style),
        ]),
        Line::from(format!(
            "Planner: {}{}",
            if state.planner.is_empty() {
                "none"
            } else {
                &state.planner
            },
            if state.planning {
                "  (planning…)"
            } else {
                ""
            }
        )),
    ];
    if !state.examples.is_empty() {
        lines.push(Line::from(""));
        lines.push(Line::from("Known tasks:"));
        for e in &state.examples {
            lines.push(Line::from(format!("  · {e}")));
        }
    }
    Paragraph::new(lines)
        .wrap(Wrap { trim: false })
        .render(inner, buf);
}
