//! Plan review and editing: the planner's subgoals, which the operator rewords, inserts, deletes,
//! reorders and accepts. During a rollout it marks the active subgoal.

use ratatui::buffer::Buffer;
use ratatui::layout::{Constraint, Rect};
use ratatui::style::{Modifier, Style};
use ratatui::text::Line;
use ratatui::widgets::{Block, Paragraph, Row, Table, Widget};

/// One subgoal row.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PlanRow {
    pub text: String,
    pub primitive: String,
    pub target: String,
}

/// What the plan pane shows.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PlanState {
    pub instruction: String,
    pub rows: Vec<PlanRow>,
    pub selected: usize,
    /// The text being typed when rewording the selected subgoal.
    pub editing: Option<String>,
    pub accepted: bool,
    /// Index of the active subgoal during a rollout.
    pub active: Option<usize>,
}

/// Draws the plan pane.
pub fn render(state: &PlanState, area: Rect, buf: &mut Buffer) {
    let title = match (state.rows.is_empty(), state.accepted) {
        (true, _) => " Plan (none yet) ".to_owned(),
        (false, true) => " Plan (accepted) ".to_owned(),
        (false, false) => " Plan (review: edit, then accept) ".to_owned(),
    };
    let block = Block::bordered().title(title);
    let inner = block.inner(area);
    block.render(area, buf);
    if state.rows.is_empty() {
        Paragraph::new(Line::from("Type a task and ask for a plan.")).render(inner, buf);
        return;
    }
    // Narrow (beside the rollout): the subgoal text gets the whole width.
    let wide = inner.width >= 56;
    let rows = state.rows.iter().enumerate().map(|(i, r)| {
        let marker = match (state.active == Some(i), i == state.selected) {
            (true, true) => "▶>",
            (true, false) => "▶ ",
            (false, true) => " >",
            (false, false) => "  ",
        };
        let text = match (&state.editing, i == state.selected) {
            (Some(t), true) => format!("{t}▏"),
            _ => r.text.clone(),
        };
        let style = if state.active == Some(i) {
            Style::default().add_modifier(Modifier::BOLD)
        } else if state.active.is_some_and(|a| i < a) {
            Style::default().add_modifier(Modifier::DIM)
        } else {
            Style::default()
        };
        let mut cells = vec![marker.to_owned(), format!("{}", i + 1), text];
        if wide {
            cells.extend([r.primitive.clone(), r.target.clone()]);
        }
        Row::new(cells).style(style)
    });
    let mut widths = vec![
        Constraint::Length(2),
        Constraint::Length(3),
        Constraint::Fill(1),
    ];
    let mut header = vec!["", "#", "subgoal"];
    if wide {
        widths.extend([Constraint::Length(11), Constraint::Length(10)]);
        header.extend(["primitive", "target"]);
    }
    let table = Table::new(rows, widths)
        .header(Row::new(header).style(Style::default().add_modifier(Modifier::UNDERLINED)));
    Widget::render(table, inner, buf);
}
