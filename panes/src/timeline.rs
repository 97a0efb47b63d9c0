//! Timeline: one episode's frames on the x axis: the predicted p_t as a braille line against the
//! tau line, `×` where p_t falls below tau (where the switcher would end the subgoal), the
//! labelled subgoal segments as coloured bands under it, the continuation labels (y = 0 at each
//! boundary, ◆ on quick-marking marks), the cursor and the selected boundary. Keyboard-only; MimicGen-style quick marking (space marks the end of
//! the current subgoal while the episode plays back).
//!
//! [`TimelineState`] holds the [`Editor`] and the view; its methods are the operations the app
//! maps keys to. [`render`] only reads it.

use ratatui::buffer::Buffer;
use ratatui::layout::Rect;
use ratatui::style::{Color, Modifier, Style};

use sadp_labels::{Edit, EditError, Editor, QuickMark};

use crate::score_chart::{
    DotColumn, ScorePlot, TAU_COLOR, render_bands, render_plot, tau_cell_row,
};

const GUTTER: u16 = 5;
const RATES: [u32; 4] = [1, 2, 4, 8];

/// The operator's verdict on an episode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Review {
    #[default]
    Unreviewed,
    Accepted,
    Rejected,
}

/// Everything the timeline shows, and the operations on it.
#[derive(Debug, Clone, PartialEq)]
pub struct TimelineState {
    /// Episode name shown in the header.
    pub episode: String,
    pub editor: Editor,
    pub tau: f32,
    /// Frames per column; 0 fits the whole episode into the width.
    pub zoom: u32,
    /// The boundary edits apply to (the end of segment `selected`).
    pub selected: usize,
    pub playing: bool,
    rate: usize,
    pub marking: Option<QuickMark>,
    pub review: Review,
    /// The last message (an edit's reason or why it was refused).
    pub message: String,
    /// Per frame: whether the operator drove it (a takeover's intervention spans read `o` on
    /// the plot's bottom row); empty when unknown.
    pub operator: Vec<bool>,
}

impl TimelineState {
    /// A timeline on `editor`, fitted to the width, paused.
    pub fn new(episode: impl Into<String>, editor: Editor, tau: f32) -> Self {
        Self {
            episode: episode.into(),
            editor,
            tau,
            zoom: 0,
            selected: 0,
            playing: false,
            rate: 0,
            marking: None,
            review: Review::Unreviewed,
            message: String::new(),
            operator: Vec::new(),
        }
    }

    fn n_frames(&self) -> u32 {
        self.editor.labels().n_frames()
    }

    fn report(&mut self, r: Result<String, EditError>) {
        self.message = match r {
            Ok(reason) => reason,
            Err(e) => e.to_string(),
        };
    }

    /// Zooms in: from fit to 4 frames per column, then halving down to 1.
    pub fn zoom_in(&mut self) {
        self.zoom = match self.zoom {
            0 => 4,
            z => (z / 2).max(1),
        };
    }

    /// Zooms out (doubles the frames per column, up to fit).
    pub fn zoom_out(&mut self) {
        self.zoom = match self.zoom {
            0 => 0,
            z if z * 2 >= self.n_frames() => 0,
            z => z * 2,
        };
    }

    /// Moves the cursor by `delta` frames (MimicGen seeks by 10).
    pub fn seek(&mut self, delta: i64) {
        self.editor.move_cursor(delta);
    }

    /// Starts or pauses playback.
    pub fn play_pause(&mut self) {
        self.playing = !self.playing;
    }

    /// Playback rate in frames per tick.
    pub fn rate(&self) -> u32 {
        RATES[self.rate]
    }

    /// Plays faster / slower (1, 2, 4, 8 frames per tick).
    pub fn faster(&mut self) {
        self.rate = (self.rate + 1).min(RATES.len() - 1);
    }

    pub fn slower(&mut self) {
        self.rate = self.rate.saturating_sub(1);
    }

    /// One playback tick (the app calls it on its clock): advances the cursor by the rate and
    /// pauses on the last frame.
    pub fn tick(&mut self) {
        if !self.playing {
            return;
        }
        self.editor.move_cursor(i64::from(self.rate()));
        if self.editor.cursor() + 1 >= self.n_frames() {
            self.playing = false;
        }
    }

    /// Jumps to the next / previous boundary and selects it.
    pub fn next_boundary(&mut self) {
        if let Some(f) = self.editor.next_boundary() {
            self.editor.set_cursor(f);
            self.selected = self.editor.current_segment();
        }
    }

    pub fn previous_boundary(&mut self) {
        if let Some(f) = self.editor.previous_boundary() {
            self.editor.set_cursor(f);
            self.selected = self.editor.current_segment();
        }
    }

    /// Jumps to the next frame where prediction and label disagree.
    pub fn next_disagreement(&mut self) {
        match self.editor.next_disagreement(self.tau) {
            Some(f) => self.editor.set_cursor(f),
            None => self.message = "no disagreement after the cursor".into(),
        }
    }

    /// Selects the boundary after / before the selected one.
    pub fn select_next(&mut self) {
        let k = self.editor.labels().segments().len();
        self.selected = (self.selected + 1).min(k.saturating_sub(2));
    }

    pub fn select_previous(&mut self) {
        self.selected = self.selected.saturating_sub(1);
    }

    /// Moves the selected boundary by `delta` frames.
    pub fn move_selected(&mut self, delta: i64) {
        let r = self.editor.move_boundary_by(self.selected, delta);
        self.report(r);
    }

    /// Moves the selected boundary to the cursor.
    pub fn move_selected_to_cursor(&mut self) {
        let r = self.editor.move_boundary_to_cursor(self.selected);
        self.report(r);
    }

    /// Snaps the selected boundary to the first predicted p_t below tau.
    pub fn snap_selected(&mut self) {
        let r = self.editor.apply(Edit::SnapBoundary {
            boundary: self.selected,
            tau: self.tau,
        });
        self.report(r);
    }

    /// Applies any other edit (split, merge, rename, insert, delete).
    pub fn edit(&mut self, edit: Edit) {
        let r = self.editor.apply(edit);
        let k = self.editor.labels().segments().len();
        self.selected = self.selected.min(k.saturating_sub(2));
        self.report(r);
    }

    pub fn undo(&mut self) {
        let r = self.editor.undo();
        self.report(r);
    }

    pub fn redo(&mut self) {
        let r = self.editor.redo();
        self.report(r);
    }

    /// Starts a quick-marking pass with the plan's subgoal texts from frame 0, playing.
    pub fn start_marking(&mut self, texts: Vec<String>) {
        match QuickMark::new(texts, self.n_frames()) {
            Ok(qm) => {
                self.marking = Some(qm);
                self.editor.set_cursor(0);
                self.playing = true;
                self.message = "marking: press space on the last frame of each subgoal".into();
            }
            Err(e) => self.message = e.to_string(),
        }
    }

    /// Space while marking: the cursor frame ends the current subgoal. The last mark applies the
    /// marks to the labels (one undoable edit) and ends the pass.
    pub fn mark(&mut self) {
        let Some(qm) = self.marking.as_mut() else {
            self.message = "not marking (start a quick-marking pass first)".into();
            return;
        };
        if let Err(e) = qm.mark(self.editor.cursor()) {
            self.message = e.to_string();
            return;
        }
        if qm.is_complete() {
            let r = self
                .marking
                .take()
                .map(QuickMark::into_edit)
                .unwrap_or(Err(EditError::NothingTo("mark")))
                .and_then(|edit| self.editor.apply(edit));
            self.playing = false;
            self.report(r);
        } else {
            self.message = format!("marked; next: end of {:?}", qm.current_text());
        }
    }

    /// Abandons the marking pass (labels unchanged).
    pub fn cancel_marking(&mut self) {
        self.marking = None;
        self.playing = false;
    }

    pub fn accept(&mut self) {
        self.review = Review::Accepted;
    }

    pub fn reject(&mut self) {
        self.review = Review::Rejected;
    }
}

fn band_style(state: &TimelineState, seg: usize) -> Style {
    let style = crate::score_chart::band_style(seg);
    if seg == state.selected || seg == state.selected + 1 {
        style.add_modifier(Modifier::BOLD)
    } else {
        style
    }
}

/// The first frame and frames per column that [`render`] uses for a data width of `width`.
pub fn view_window(state: &TimelineState, width: u16) -> (u32, u32) {
    let n = state.n_frames();
    let w = u32::from(width.max(1));
    if state.zoom == 0 {
        return (0, n.div_ceil(w).max(1));
    }
    let fpc = state.zoom;
    let span = w * fpc;
    if span >= n {
        return (0, fpc);
    }
    let start = state.editor.cursor().saturating_sub(span / 2).min(n - span);
    (start - start % fpc, fpc)
}

/// Draws the timeline into `area` (at least 8 rows for the p_t curve to show).
pub fn render(state: &TimelineState, area: Rect, buf: &mut Buffer) {
    if area.width <= GUTTER + 2 || area.height < 5 {
        return;
    }
    let labels = state.editor.labels();
    let scores = state.editor.scores();
    let width = area.width - GUTTER;
    let (start, fpc) = view_window(state, width);
    let n = labels.n_frames();
    let frames_of = |col: u16| {
        let a = start + u32::from(col) * fpc;
        a..(a + fpc).min(n)
    };
    let cursor_col = (state.editor.cursor() >= start)
        .then(|| (state.editor.cursor() - start) / fpc)
        .filter(|c| *c < u32::from(width))
        .map(|c| c as u16);
    let x0 = area.x + GUTTER;

    // Header.
    let mut head = format!(
        "{}  frame {}/{n}  boundary {}  tau {:.2}  zoom {}",
        state.episode,
        state.editor.cursor(),
        state.selected + 1,
        state.tau,
        if state.zoom == 0 {
            "fit".to_owned()
        } else {
            format!("{fpc}f/col")
        }
    );
    if state.playing {
        head.push_str(&format!("  ▶ ×{}", state.rate()));
    }
    if state.editor.is_dirty() {
        head.push_str("  [edited]");
    }
    match state.review {
        Review::Accepted => head.push_str("  [accepted]"),
        Review::Rejected => head.push_str("  [rejected]"),
        Review::Unreviewed => {}
    }
    buf.set_stringn(area.x, area.y, &head, area.width as usize, Style::default());

    // p_t (per dot column the range of its frames' scores, so that dips show) against tau.
    let rows = area.height.saturating_sub(5).max(1);
    let plot = Rect::new(x0, area.y + 1, width, rows);
    let half = |col: u16, k: u32| {
        let r = frames_of(col);
        match (fpc, k) {
            (1, _) => r,
            (_, 0) => r.start..(r.start + fpc / 2).min(r.end),
            _ => (r.start + fpc / 2).min(r.end)..r.end,
        }
    };
    let score = |f: u32| scores.get(f as usize).copied().flatten();
    let columns: Vec<Option<DotColumn>> = (0..width)
        .flat_map(|col| [half(col, 0), half(col, 1)])
        .map(|r| DotColumn::of(r.filter_map(&score)))
        .collect();
    // Where p_t falls below tau: the frames the predicted switcher would end a subgoal on.
    let switches: Vec<u16> = (start..(start + u32::from(width) * fpc).min(n))
        .filter(|&f| {
            let below = |f: u32| score(f).is_some_and(|p| p < state.tau);
            below(f) && (f == 0 || !below(f - 1))
        })
        .map(|f| ((f - start) / fpc) as u16)
        .collect();
    let chart = ScorePlot {
        columns: &columns,
        tau: state.tau,
        switches: &switches,
        tau_span: (0..width)
            .take_while(|&col| frames_of(col).start < n)
            .count() as u16,
        line: Color::White,
    };
    render_plot(&chart, plot, buf);
    buf.set_string(area.x, plot.y, "p_t", Style::default());
    buf.set_string(
        area.x,
        plot.y + tau_cell_row(state.tau, rows),
        "tau",
        Style::default().fg(TAU_COLOR),
    );
    // Frames the operator drove read `o` on the bottom row (intervention spans); other frames
    // without a score (no policy ran) read `?`.
    for col in 0..width {
        let r = frames_of(col);
        let operator = |f: u32| state.operator.get(f as usize).copied().unwrap_or(false);
        if r.start < n && r.clone().any(operator) {
            buf[(x0 + col, plot.bottom() - 1)]
                .set_symbol("o")
                .set_style(Style::default().fg(Color::White).bg(Color::Red));
        } else if r.start < n && r.clone().all(|f| score(f).is_none()) {
            buf[(x0 + col, plot.bottom() - 1)]
                .set_symbol("?")
                .set_style(Style::default().fg(Color::DarkGray));
        }
    }

    // Segment bands with texts, under the curve.
    let y_band = plot.bottom();
    buf.set_string(area.x, y_band, "sg", Style::default());
    let bands: Vec<Option<usize>> = (0..width)
        .map(|col| {
            let f = frames_of(col).start;
            (f < n).then(|| labels.segment_of(f).unwrap_or(0))
        })
        .collect();
    render_bands(
        &bands,
        x0,
        y_band,
        &|seg| labels.segments()[seg].text.clone(),
        &|seg| band_style(state, seg),
        buf,
    );

    // Continuation labels: 0 on a boundary, · elsewhere; the selected boundary is marked ▼.
    let y_lab = y_band + 1;
    buf.set_string(area.x, y_lab, "y", Style::default());
    let sel_frame = labels.segments().get(state.selected).map(|s| s.last);
    for col in 0..width {
        let r = frames_of(col);
        if r.start >= n {
            break;
        }
        let boundary = labels.segments().iter().find(|s| r.contains(&s.last));
        let marked = state
            .marking
            .as_ref()
            .is_some_and(|qm| qm.marks().iter().any(|m| r.contains(m)));
        let (sym, style) = match boundary {
            _ if marked => (
                "◆",
                Style::default()
                    .fg(Color::White)
                    .add_modifier(Modifier::BOLD),
            ),
            Some(s) if Some(s.last) == sel_frame && s.last + 1 < n => (
                "▼",
                Style::default()
                    .fg(Color::Yellow)
                    .add_modifier(Modifier::BOLD),
            ),
            Some(_) => ("0", Style::default().fg(Color::Yellow)),
            None => ("·", Style::default().fg(Color::DarkGray)),
        };
        buf[(x0 + col, y_lab)].set_symbol(sym).set_style(style);
    }

    // Axis with the cursor and frame ticks.
    let y_axis = y_lab + 1;
    if y_axis < area.bottom() {
        let mut col = 0u16;
        while col < width {
            let label = frames_of(col).start.to_string();
            if frames_of(col).start >= n || col + 1 + label.len() as u16 > width {
                break;
            }
            buf.set_string(x0 + col, y_axis, "|", Style::default().fg(Color::DarkGray));
            buf.set_string(
                x0 + col + 1,
                y_axis,
                &label,
                Style::default().fg(Color::DarkGray),
            );
            col += 12;
        }
        if let Some(c) = cursor_col {
            buf[(x0 + c, y_axis)].set_symbol("▲").set_style(
                Style::default()
                    .fg(Color::White)
                    .add_modifier(Modifier::BOLD),
            );
        }
    }
    if let Some(c) = cursor_col {
        for y in plot.y..y_axis.min(area.bottom()) {
            let cell = &mut buf[(x0 + c, y)];
            let style = cell.style().add_modifier(Modifier::REVERSED);
            cell.set_style(style);
        }
    }

    // Status line: marking progress or the last message.
    let y_msg = y_axis + 1;
    if y_msg < area.bottom() {
        let line = match &state.marking {
            Some(qm) => format!(
                "marking {}/{}: space = end of {:?}   (esc cancels)",
                qm.marks().len(),
                qm.expected(),
                qm.current_text()
            ),
            None => state.message.clone(),
        };
        buf.set_stringn(area.x, y_msg, &line, area.width as usize, Style::default());
    }
}
