//! The episode list from the store: task, length, success, review and queue state, with a filter.

use ratatui::buffer::Buffer;
use ratatui::layout::{Constraint, Rect};
use ratatui::style::{Modifier, Style};
use ratatui::text::Line;
use ratatui::widgets::{Block, Paragraph, Row, Table, Widget};

use crate::text::success_mark;

/// One episode of the store.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct EpisodeRow {
    /// Store id.
    pub id: String,
    pub task: String,
    pub frames: u32,
    pub success: Option<bool>,
    /// `unreviewed`, `accepted`, `rejected`.
    pub review: String,
    /// Queue state (`queued`, `exported`, …) or empty.
    pub queue: String,
    /// `policy`, `teleop`, `script`.
    pub source: String,
}

/// What the episodes pane shows.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct EpisodesState {
    pub rows: Vec<EpisodeRow>,
    pub selected: usize,
    /// Substring filter on task, review and queue state (empty: all).
    pub filter: String,
    pub filter_editing: bool,
}

impl EpisodesState {
    /// Indices of the rows that pass the filter.
    pub fn visible(&self) -> Vec<usize> {
        let f = self.filter.to_lowercase();
        self.rows
            .iter()
            .enumerate()
            .filter(|(_, r)| {
                f.is_empty()
                    || r.task.to_lowercase().contains(&f)
                    || r.review.contains(&f)
                    || r.queue.contains(&f)
                    || r.source.contains(&f)
            })
            .map(|(i, _)| i)
            .collect()
    }
}

/// Draws the episodes pane.
pub fn render(state: &EpisodesState, area: Rect, buf: &mut Buffer) {
    let visible = state.visible();
    let title = if state.filter.is_empty() && !state.filter_editing {
        format!(" Episodes ({}) ", state.rows.len())
    } else {
        format!(
            " Episodes ({}/{}) filter: {}{} ",
            visible.len(),
            state.rows.len(),
            state.filter,
            if state.filter_editing { "▏" } else { "" }
        )
    };
    let block = Block::bordered().title(title);
    let inner = block.inner(area);
    block.render(area, buf);
    if visible.is_empty() {
        Paragraph::new(Line::from(
            "No episodes. Record a rollout or a teleop demonstration.",
        ))
        .render(inner, buf);
        return;
    }
    let rows = visible.iter().map(|&i| {
        let r = &state.rows[i];
        let style = if i == state.selected {
            Style::default().add_modifier(Modifier::REVERSED)
        } else {
            Style::default()
        };
        Row::new(vec![
            r.id.clone(),
            r.task.clone(),
            r.frames.to_string(),
            success_mark(r.success).to_owned(),
            r.review.clone(),
            r.queue.clone(),
            r.source.clone(),
        ])
        .style(style)
    });
    let table = Table::new(
        rows,
        [
            Constraint::Length(6),
            Constraint::Fill(1),
            Constraint::Length(6),
            Constraint::Length(7),
            Constraint::Length(10),
            Constraint::Length(9),
            Constraint::Length(7),
        ],
    )
    .header(
        Row::new(vec![
            "id", "task", "frames", "success", "review", "queue", "source",
        ])
        .style(Style::default().add_modifier(Modifier::UNDERLINED)),
    );
    Widget::render(table, inner, buf);
}
