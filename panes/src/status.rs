//! The status line: the latest error or notice, and the key hints of the current mode.

use ratatui::buffer::Buffer;
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::style::{Color, Modifier, Style};
use ratatui::text::Line;
use ratatui::widgets::{Paragraph, Widget};

use crate::text::clip;

/// How serious a status message is.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum Level {
    #[default]
    Info,
    Warn,
    Error,
}

/// What the status line shows.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct StatusState {
    pub message: Option<(Level, String)>,
    /// Key hints, generated from the keymap.
    pub help: String,
}

/// Draws the status line (two rows: message, hints).
pub fn render(state: &StatusState, area: Rect, buf: &mut Buffer) {
    let [msg, help] = Layout::vertical([Constraint::Length(1), Constraint::Length(1)]).areas(area);
    let w = area.width as usize;
    if let Some((level, text)) = &state.message {
        let (prefix, style) = match level {
            Level::Info => ("", Style::default()),
            Level::Warn => ("warning: ", Style::default().fg(Color::Yellow)),
            Level::Error => (
                "error: ",
                Style::default().fg(Color::Red).add_modifier(Modifier::BOLD),
            ),
        };
        Paragraph::new(Line::from(clip(&format!("{prefix}{text}"), w)).style(style))
            .render(msg, buf);
    }
    Paragraph::new(
        Line::from(clip(&state.help, w)).style(Style::default().add_modifier(Modifier::DIM)),
    )
    .render(help, buf);
}
