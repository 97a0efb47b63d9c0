//! Annotation: one episode's subgoal segments, with the frame cursor and the selected boundary,
//! as a proportional bar and a table. The screen draws the [`crate::timeline`] strip (bands,
//! labels, p_t against tau) under it when the terminal is tall enough.

use ratatui::buffer::Buffer;
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::style::{Color, Modifier, Style};
use ratatui::text::Line;
use ratatui::widgets::{Block, Paragraph, Row, Table, Widget};

/// One labelled segment.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SegmentRow {
    pub text: String,
    pub first: u32,
    pub last: u32,
}

/// What the annotation pane shows.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct AnnotationState {
    /// Episode id and task.
    pub episode: String,
    pub n_frames: u32,
    pub segments: Vec<SegmentRow>,
    /// The boundary being edited: the end of segment `selected`.
    pub selected: usize,
    /// Frame cursor.
    pub cursor: u32,
    /// Label revision shown (store id) and whether unsaved edits exist.
    pub revision: String,
    pub dirty: bool,
    pub review: String,
    /// Per frame: whether the operator drove it (teleop, or a takeover's intervention span).
    pub operator: Vec<bool>,
}

const PALETTE: [Color; 6] = [
    Color::Blue,
    Color::Green,
    Color::Magenta,
    Color::Cyan,
    Color::Yellow,
    Color::Red,
];

/// Draws the annotation pane.
pub fn render(state: &AnnotationState, area: Rect, buf: &mut Buffer) {
    let title = if state.episode.is_empty() {
        " Annotate ".to_owned()
    } else {
        format!(
            " Annotate {} [{}{}] ",
            state.episode,
            state.review,
            if state.dirty { ", edited" } else { "" }
        )
    };
    let block = Block::bordered().title(title);
    let inner = block.inner(area);
    block.render(area, buf);
    if state.segments.is_empty() {
        Paragraph::new(Line::from("Open an episode from the episode list (Enter)."))
            .render(inner, buf);
        return;
    }
    let [head, bar, table] = Layout::vertical([
        Constraint::Length(1),
        Constraint::Length(2),
        Constraint::Min(1),
    ])
    .areas(inner);
    Paragraph::new(Line::from(format!(
        "frames {}   cursor {}   revision {}   boundary: end of segment {}",
        state.n_frames,
        state.cursor,
        state.revision,
        state.selected + 1
    )))
    .render(head, buf);
    render_bar(state, bar, buf);
    let rows = state.segments.iter().enumerate().map(|(i, s)| {
        let style = if i == state.selected {
            Style::default().add_modifier(Modifier::REVERSED)
        } else {
            Style::default()
        };
        Row::new(vec![
            format!("{}", i + 1),
            s.text.clone(),
            s.first.to_string(),
            s.last.to_string(),
            (s.last + 1 - s.first.min(s.last)).to_string(),
        ])
        .style(style)
    });
    Widget::render(
        Table::new(
            rows,
            [
                Constraint::Length(3),
                Constraint::Fill(1),
                Constraint::Length(6),
                Constraint::Length(6),
                Constraint::Length(6),
            ],
        )
        .header(
            Row::new(vec!["#", "subgoal", "first", "last", "len"])
                .style(Style::default().add_modifier(Modifier::UNDERLINED)),
        ),
        table,
        buf,
    );
}

/// One row of coloured spans proportional to segment length, and a row with the cursor.
fn render_bar(state: &AnnotationState, area: Rect, buf: &mut Buffer) {
    let w = area.width as u32;
    if w == 0 || state.n_frames == 0 {
        return;
    }
    let col_of = |frame: u32| ((frame as u64 * w as u64) / state.n_frames as u64) as u16;
    for (i, s) in state.segments.iter().enumerate() {
        let (a, b) = (col_of(s.first), col_of(s.last + 1).max(col_of(s.first) + 1));
        for x in a..b.min(area.width) {
            let sym = if i % 2 == 0 { "█" } else { "▓" };
            buf[(area.x + x, area.y)]
                .set_symbol(sym)
                .set_style(Style::default().fg(PALETTE[i % PALETTE.len()]));
        }
    }
    if area.height > 1 {
        let x = col_of(state.cursor).min(area.width - 1);
        buf[(area.x + x, area.y + 1)].set_symbol("▲");
    }
}
