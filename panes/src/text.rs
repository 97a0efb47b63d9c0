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

/// `text` in lines of at most `width` characters: broken at spaces where it can, inside a word
/// where a word is longer than a line, and at every newline. Nothing is dropped but the spaces a
/// line breaks at.
pub(crate) fn wrap(text: &str, width: usize) -> Vec<String> {
    let width = width.max(1);
    let mut out = Vec::new();
    for para in text.split('\n') {
        let mut line = String::new();
        let mut len = 0;
        for word in para.split(' ') {
            let wlen = word.chars().count();
            if len > 0 && len + 1 + wlen <= width {
                line.push(' ');
                line.push_str(word);
                len += 1 + wlen;
                continue;
            }
            if len > 0 {
                out.push(std::mem::take(&mut line));
            }
            // A word longer than a line is split into pieces of the width.
            let chars: Vec<char> = word.chars().collect();
            let mut pieces = chars.chunks(width).peekable();
            len = 0;
            while let Some(piece) = pieces.next() {
                if pieces.peek().is_some() {
                    out.push(piece.iter().collect());
                } else {
                    line = piece.iter().collect();
                    len = piece.len();
                }
            }
        }
        out.push(line);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::wrap;

    #[test]
    fn wrap_breaks_at_spaces_splits_long_words_and_keeps_every_character() {
        assert_eq!(wrap("a bb ccc dddd", 6), ["a bb", "ccc", "dddd"]);
        assert_eq!(wrap("abcdefghij", 4), ["abcd", "efgh", "ij"]);
        assert_eq!(wrap("x\ny", 10), ["x", "y"]);
        assert_eq!(wrap("", 5), [""]);
        let text = "stopped by an error: link: no RTDE state for 600 ms (late threshold 500 ms)";
        let lines = wrap(text, 9);
        assert!(lines.iter().all(|l| l.chars().count() <= 9), "{lines:?}");
        assert_eq!(lines.concat().replace(' ', ""), text.replace(' ', ""));
    }
}
