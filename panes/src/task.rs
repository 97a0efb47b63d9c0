//! Task entry: the operator types an instruction and asks the planner for a plan.

use ratatui::buffer::Buffer;
use ratatui::layout::Rect;
use ratatui::style::{Modifier, Style};
use ratatui::text::{Line, Span};
use ratatui::widgets::{Block, Paragraph, Widget};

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

/// Width of one column of the known-task list: the longest instruction and its bullet.
fn column_width(state: &TaskState) -> usize {
    state
        .examples
        .iter()
        .map(|e| e.chars().count() + 4)
        .max()
        .unwrap_or(0)
}

/// How many columns and rows the known-task list takes at inner width `width`.
fn example_grid(state: &TaskState, width: u16) -> (usize, usize) {
    let n = state.examples.len();
    if n == 0 {
        return (0, 0);
    }
    let cols = (usize::from(width) / column_width(state).max(1)).clamp(1, n);
    (cols, n.div_ceil(cols))
}

/// The height (with borders) the pane needs at `width` to list every known task.
pub fn height(state: &TaskState, width: u16) -> u16 {
    let (_, rows) = example_grid(state, width.saturating_sub(2));
    // Borders, instruction, planner; a heading and the list when there are known tasks.
    let list = if rows == 0 { 0 } else { rows + 1 };
    (4 + list) as u16
}

/// Draws the task-entry pane: the instruction being typed, the planner, and every instruction
/// the built-in planner knows, in as many columns as fit.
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
    let (cols, rows) = example_grid(state, inner.width);
    if rows > 0 {
        lines.push(Line::from(format!(
            "Known tasks ({}; type one, or your own):",
            state.examples.len()
        )));
        let w = column_width(state);
        // Column-major: read down, then across.
        for r in 0..rows {
            let row: String = (0..cols)
                .filter_map(|c| state.examples.get(c * rows + r))
                .map(|e| format!("{:<w$}", format!("  · {e}")))
                .collect();
            lines.push(Line::from(row.trim_end().to_owned()));
        }
    }
    Paragraph::new(lines).render(inner, buf);
}
