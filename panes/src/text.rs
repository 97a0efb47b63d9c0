//! Small text helpers shared by the panes.

use ratatui::buffer::Buffer;

/// The buffer as plain text, one line per row, trailing spaces trimmed (headless snapshots and
/// the tmux test compare screens as text).
pub fn buffer_to_text(buf: &Buffer) -> String {
    let area = buf.area;
    let mut out = String::with_capacity((area.width as usize + 1) * area.height as usize);
    for y in area.top()..area.bottom() {
        let mut line = String::with_capacity(area.width as usize);
        for x in area.left()..area.right() {
            line.push_str(buf[(x, y)].symbol());
        }
        out.push_str(line.trim_end());
        out.push('\n');
    }
    out
}

/// `text` cut to `max` characters with an ellipsis.
pub(crate) fn clip(text: &str, max: usize) -> String {
    if text.chars().count() <= max {
        return text.to_owned();
    }
    let mut s: String = text.chars().take(max.saturating_sub(1)).collect();
    s.push('…');
    s
}

/// Formats an optional success flag the way every pane shows it.
pub(crate) fn success_mark(success: Option<bool>) -> &'static str {
    match success {
        Some(true) => "yes",
        Some(false) => "no",
        None => "?",
    }
}
