//! The retraining queue: queued episodes, export, training progress and deployable bundles.

use ratatui::buffer::Buffer;
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::style::{Modifier, Style};
use ratatui::text::Line;
use ratatui::widgets::{Block, Gauge, Paragraph, Row, Table, Widget};

/// One queue entry.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct QueueRow {
    pub episode: String,
    pub task: String,
    /// `queued`, `exported`, `training`, `trained`, `deployed`, `failed`.
    pub state: String,
}

/// A policy bundle known to the store.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct BundleRow {
    pub id: String,
    pub path: String,
    pub deployed: bool,
    /// Corrected episodes (operator takeovers) it was trained on, from its provenance, when the
    /// bundle says.
    pub corrected: Option<u64>,
}

/// A long job (export or training) in progress.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Progress {
    pub label: String,
    /// 0..=1.
    pub ratio: f64,
}

/// What the queue pane shows.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct QueueState {
    pub rows: Vec<QueueRow>,
    pub bundles: Vec<BundleRow>,
    pub selected_bundle: usize,
    /// Last export folder.
    pub last_export: Option<String>,
    pub job: Option<Progress>,
}

/// Draws the queue pane.
pub fn render(state: &QueueState, area: Rect, buf: &mut Buffer) {
    let block = Block::bordered().title(format!(" Queue ({} episodes) ", state.rows.len()));
    let inner = block.inner(area);
    block.render(area, buf);
    let [list, info, bundles] = Layout::vertical([
        Constraint::Fill(2),
        Constraint::Length(2),
        Constraint::Fill(1),
    ])
    .areas(inner);
    if state.rows.is_empty() {
        Paragraph::new("Nothing queued. Accept episodes and queue them from the episode list.")
            .render(list, buf);
    } else {
        let rows = state
            .rows
            .iter()
            .map(|r| Row::new(vec![r.episode.clone(), r.task.clone(), r.state.clone()]));
        Widget::render(
            Table::new(
                rows,
                [
                    Constraint::Length(6),
                    Constraint::Fill(1),
                    Constraint::Length(9),
                ],
            )
            .header(
                Row::new(vec!["id", "task", "state"])
                    .style(Style::default().add_modifier(Modifier::UNDERLINED)),
            ),
            list,
            buf,
        );
    }
    let [export_line, job_line] =
        Layout::vertical([Constraint::Length(1), Constraint::Length(1)]).areas(info);
    Paragraph::new(Line::from(format!(
        "last export: {}",
        state.last_export.as_deref().unwrap_or("none")
    )))
    .render(export_line, buf);
    match &state.job {
        Some(p) => Gauge::default()
            .ratio(p.ratio.clamp(0.0, 1.0))
            .label(format!(
                "{} {:.0}%",
                p.label,
                p.ratio.clamp(0.0, 1.0) * 100.0
            ))
            .render(job_line, buf),
        None => Paragraph::new("no job running").render(job_line, buf),
    }
    let lines: Vec<Line> = if state.bundles.is_empty() {
        vec![Line::from("bundles: none registered")]
    } else {
        state
            .bundles
            .iter()
            .enumerate()
            .map(|(i, b)| {
                let sel = if i == state.selected_bundle { ">" } else { " " };
                let dep = if b.deployed { " (deployed)" } else { "" };
                let seen = b
                    .corrected
                    .map(|c| format!(" · trained on {c} corrected episodes"))
                    .unwrap_or_default();
                Line::from(format!("{sel} bundle {} {}{dep}{seen}", b.id, b.path))
            })
            .collect()
    };
    Paragraph::new(lines).render(bundles, buf);
}
