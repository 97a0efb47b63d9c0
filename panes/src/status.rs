//! The status line: the latest error or notice (with a hint that the event log holds the ones
//! before it), and the key hints of the current mode.

use ratatui::buffer::Buffer;
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::style::{Color, Modifier, Style};
use ratatui::text::{Line, Span};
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
    /// Right of the message: that the event log holds more (`l log: 12 more, 2 errors`); empty:
    /// nothing more to see.
    pub log_hint: String,
}

/// Draws the status line (two rows: message and log hint, key hints).
pub fn render(state: &StatusState, area: Rect, buf: &mut Buffer) {
    let [msg, help] = Layout::vertical([Constraint::Length(1), Constraint::Length(1)]).areas(area);
    let w = area.width as usize;
    let hint = if state.log_hint.is_empty() || state.log_hint.chars().count() + 12 > w {
        String::new()
    } else {
        format!("  {}", state.log_hint)
    };
    let room = w - hint.chars().count();
    let mut spans = Vec::new();
    if let Some((level, text)) = &state.message {
        let (prefix, style) = match level {
            Level::Info => ("", Style::default()),
            Level::Warn => ("warning: ", Style::default().fg(Color::Yellow)),
            Level::Error => (
                "error: ",
                Style::default().fg(Color::Red).add_modifier(Modifier::BOLD),
            ),
        };
        let text = clip(&format!("{prefix}{text}"), room);
        let pad = room - text.chars().count();
        spans.push(Span::styled(text, style));
        spans.push(Span::raw(" ".repeat(pad)));
    } else {
        spans.push(Span::raw(" ".repeat(room)));
    }
    if !hint.is_empty() {
        spans.push(Span::styled(
            hint,
            Style::default().fg(Color::Cyan).add_modifier(Modifier::DIM),
        ));
    }
    Paragraph::new(Line::from(spans)).render(msg, buf);
    Paragraph::new(
        Line::from(clip(&state.help, w)).style(Style::default().add_modifier(Modifier::DIM)),
    )
    .render(help, buf);
}
