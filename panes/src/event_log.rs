//! The event log: every message the status line showed (time, level, the whole text with its
//! error causes), kept in a bounded list, and the view that scrolls through it. The status line
//! shows only the latest message; this keeps the ones before it, so the cause of an error that
//! stopped a run is still there after the next notice.

use std::collections::VecDeque;

use ratatui::buffer::Buffer;
use ratatui::layout::Rect;
use ratatui::style::{Color, Modifier, Style};
use ratatui::text::{Line, Span};
use ratatui::widgets::{Block, Clear, Paragraph, Widget};

use crate::status::Level;
use crate::text::wrap;

/// How many messages the log keeps; older ones are dropped (and counted).
pub const CAPACITY: usize = 1000;

/// One message.
#[derive(Debug, Clone, PartialEq)]
pub struct LogEntry {
    /// Its number since start-up (1 for the first), so a reader can ask for what is new.
    pub seq: u64,
    /// Wall-clock time of day, as shown (`16:20:31`).
    pub time: String,
    pub level: Level,
    /// The whole text, never cut.
    pub text: String,
}

/// The bounded list of messages, oldest first.
#[derive(Debug, Clone, PartialEq)]
pub struct EventLog {
    entries: VecDeque<LogEntry>,
    capacity: usize,
    dropped: u64,
    last_seq: u64,
}

impl Default for EventLog {
    fn default() -> Self {
        Self::with_capacity(CAPACITY)
    }
}

impl EventLog {
    /// A log that keeps at most `capacity` messages (at least one).
    pub fn with_capacity(capacity: usize) -> Self {
        let capacity = capacity.max(1);
        Self {
            entries: VecDeque::with_capacity(capacity.min(CAPACITY)),
            capacity,
            dropped: 0,
            last_seq: 0,
        }
    }

    /// Appends a message, dropping the oldest when full.
    pub fn push(&mut self, time: impl Into<String>, level: Level, text: impl Into<String>) {
        if self.entries.len() == self.capacity {
            self.entries.pop_front();
            self.dropped += 1;
        }
        self.last_seq += 1;
        self.entries.push_back(LogEntry {
            seq: self.last_seq,
            time: time.into(),
            level,
            text: text.into(),
        });
    }

    /// The kept messages, oldest first.
    pub fn entries(&self) -> impl DoubleEndedIterator<Item = &LogEntry> + ExactSizeIterator {
        self.entries.iter()
    }

    /// The kept messages newer than `seq` (what a reader that saw up to `seq` has not seen).
    pub fn since(&self, seq: u64) -> impl Iterator<Item = &LogEntry> {
        // Numbers are consecutive: the newest `last_seq - seq` entries (those still kept).
        let new = self
            .last_seq
            .saturating_sub(seq)
            .min(self.entries.len() as u64) as usize;
        self.entries.range(self.entries.len() - new..)
    }

    /// The number of the latest message (0: none yet).
    pub fn last_seq(&self) -> u64 {
        self.last_seq
    }

    pub fn len(&self) -> usize {
        self.entries.len()
    }

    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// How many old messages were dropped to stay within the capacity.
    pub fn dropped(&self) -> u64 {
        self.dropped
    }

    /// How many kept messages are errors.
    pub fn errors(&self) -> usize {
        self.entries
            .iter()
            .filter(|e| e.level == Level::Error)
            .count()
    }

    /// The kept messages the view shows: all, or only the errors.
    pub fn shown(&self, errors_only: bool) -> Vec<&LogEntry> {
        self.entries
            .iter()
            .filter(|e| !errors_only || e.level == Level::Error)
            .collect()
    }
}

/// How the log view is open.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LogView {
    pub open: bool,
    pub errors_only: bool,
    /// How many of the shown messages are below the view (0: the newest is at the bottom).
    pub back: usize,
}

/// Draws the log over `area`: the newest shown message at the bottom (or `back` messages above
/// it), each wrapped to the width under its time and level; when the oldest message is reached
/// the view is filled downwards instead.
pub fn render(log: &EventLog, view: &LogView, area: Rect, buf: &mut Buffer) {
    Clear.render(area, buf);
    let shown = log.shown(view.errors_only);
    let back = view.back.min(shown.len().saturating_sub(1));
    let block = Block::bordered().title(title(log, view, shown.len(), back));
    let inner = block.inner(area);
    block.render(area, buf);
    if inner.height == 0 || inner.width == 0 {
        return;
    }
    if shown.is_empty() {
        let what = if view.errors_only {
            "no errors"
        } else {
            "no messages yet"
        };
        Paragraph::new(Line::from(what).style(Style::default().add_modifier(Modifier::DIM)))
            .render(inner, buf);
        return;
    }
    let rows = inner.height as usize;
    let width = inner.width as usize;
    let last = shown.len() - 1 - back;
    // Upwards from the anchor until the view is full …
    let mut above: Vec<Vec<Line>> = Vec::new();
    let mut used = 0;
    for entry in shown[..=last].iter().rev() {
        let lines = entry_lines(entry, width);
        used += lines.len();
        above.push(lines);
        if used >= rows {
            break;
        }
    }
    let mut lines: Vec<Line> = above.into_iter().rev().flatten().collect();
    // … then, at the oldest message, downwards from the anchor.
    for entry in &shown[last + 1..] {
        if lines.len() >= rows {
            break;
        }
        lines.extend(entry_lines(entry, width));
    }
    let lines = if used > rows {
        // The oldest message in view is cut at its top: keep the rows the view has.
        lines.split_off(used - rows)
    } else {
        lines.truncate(rows);
        lines
    };
    Paragraph::new(lines).render(inner, buf);
}

/// The largest useful `back` for a view over `area`: where the oldest shown message is at the top
/// of a full view (scrolling further up would change nothing). 0 when everything fits.
pub fn max_back(log: &EventLog, errors_only: bool, area: Rect) -> usize {
    let inner = Block::bordered().inner(area);
    let (rows, width) = (inner.height as usize, inner.width as usize);
    let shown = log.shown(errors_only);
    if rows == 0 || width == 0 {
        return shown.len().saturating_sub(1);
    }
    let mut used = 0;
    for (i, entry) in shown.iter().enumerate() {
        used += entry_lines(entry, width).len();
        if used >= rows {
            // Anchored here (or just above, when this one would be cut) the view starts at the
            // oldest message.
            let top = if used == rows { i } else { i.saturating_sub(1) };
            return shown.len() - 1 - top;
        }
    }
    0
}

fn title(log: &EventLog, view: &LogView, shown: usize, back: usize) -> String {
    let mut t = format!(" Event log · {} · errors {}", log.len(), log.errors());
    if log.dropped() > 0 {
        t.push_str(&format!(" · dropped {}", log.dropped()));
    }
    if view.errors_only {
        t.push_str(&format!(" · only errors ({shown})"));
    }
    if back > 0 {
        t.push_str(&format!(" · ↓ {back} newer"));
    }
    t.push(' ');
    t
}

/// One message as screen lines: `time level text`, continuation lines indented under the text.
fn entry_lines(entry: &LogEntry, width: usize) -> Vec<Line<'static>> {
    let (tag, style) = match entry.level {
        Level::Info => ("info ", Style::default()),
        Level::Warn => ("warn ", Style::default().fg(Color::Yellow)),
        Level::Error => (
            "error",
            Style::default().fg(Color::Red).add_modifier(Modifier::BOLD),
        ),
    };
    let prefix = format!("{} {tag} ", entry.time);
    let indent = prefix.chars().count();
    // A view narrower than the prefix still shows the text, without the indent.
    let (indent, text_width) = if width > indent + 8 {
        (indent, width - indent)
    } else {
        (0, width)
    };
    let mut out = Vec::new();
    for (i, piece) in wrap(&entry.text, text_width).into_iter().enumerate() {
        if i == 0 && indent > 0 {
            out.push(Line::from(vec![
                Span::styled(prefix.clone(), Style::default().add_modifier(Modifier::DIM)),
                Span::styled(piece, style),
            ]));
        } else {
            out.push(Line::from(vec![
                Span::raw(" ".repeat(indent)),
                Span::styled(piece, style),
            ]));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_full_log_drops_the_oldest_and_counts_it() {
        let mut log = EventLog::with_capacity(3);
        for i in 0..5 {
            log.push("00:00:00", Level::Info, format!("m{i}"));
        }
        let texts: Vec<_> = log.entries().map(|e| e.text.as_str()).collect();
        assert_eq!(texts, ["m2", "m3", "m4"]);
        assert_eq!(log.dropped(), 2);
        assert_eq!(log.last_seq(), 5);
        let new: Vec<_> = log.since(3).map(|e| e.text.as_str()).collect();
        assert_eq!(new, ["m3", "m4"]);
        assert_eq!(log.since(0).count(), 3, "dropped ones are gone");
        assert_eq!(log.since(5).count(), 0);
    }
}
