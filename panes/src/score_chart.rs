//! The continuation-score chart that the rollout pane and the annotate timeline share: p_t drawn
//! as a braille line (a cell holds 2 × 4 dots, so one cell column shows two samples), tau as a
//! line of its own colour across the plot, each switch point marked `×` on the tau line, and the
//! subgoal bands in a row of their own under the plot.
//!
//! The callers turn their data into [`DotColumn`]s (one per braille dot column, left to right)
//! and band indices per cell column; this module only draws.

use ratatui::buffer::Buffer;
use ratatui::layout::Rect;
use ratatui::style::{Color, Modifier, Style};

/// Band colours, one per subgoal (cycled).
pub(crate) const PALETTE: [Color; 6] = [
    Color::Blue,
    Color::Green,
    Color::Magenta,
    Color::Cyan,
    Color::Yellow,
    Color::Red,
];

/// Colour of the tau line and its label.
pub(crate) const TAU_COLOR: Color = Color::Yellow;
/// Colour of p_t where it is below tau.
pub(crate) const LOW_COLOR: Color = Color::Red;
/// The mark of a switch point on the tau line.
pub(crate) const SWITCH_MARK: &str = "×";

/// p_t over one braille dot column: its first, last, lowest and highest score. Several frames
/// fall into one column when the view is zoomed out; drawing their whole range keeps every dip.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct DotColumn {
    first: f32,
    last: f32,
    lo: f32,
    hi: f32,
}

impl DotColumn {
    /// The column of `scores` (non-finite ones skipped); `None` when none is left.
    pub(crate) fn of(scores: impl IntoIterator<Item = f32>) -> Option<Self> {
        let mut it = scores.into_iter().filter(|p| p.is_finite());
        let first = it.next()?;
        let mut c = Self {
            first,
            last: first,
            lo: first,
            hi: first,
        };
        for p in it {
            c.last = p;
            c.lo = c.lo.min(p);
            c.hi = c.hi.max(p);
        }
        Some(c)
    }
}

/// What [`render_plot`] draws.
pub(crate) struct ScorePlot<'a> {
    /// One entry per dot column (two per cell column), from the left edge; `None`: no score.
    pub(crate) columns: &'a [Option<DotColumn>],
    pub(crate) tau: f32,
    /// Cell columns (counted from the plot's left edge) holding a switch point.
    pub(crate) switches: &'a [u16],
    /// How many cell columns, from the left edge, the tau line spans (the episode's frames, or
    /// the whole plot for a rollout still going on).
    pub(crate) tau_span: u16,
    /// Colour of p_t at or above tau.
    pub(crate) line: Color,
}

/// The braille dot bit of dot (`dx` 0..2, `dy` 0..4) in a cell.
const DOT_BITS: [[u8; 2]; 4] = [[0x01, 0x08], [0x02, 0x10], [0x04, 0x20], [0x40, 0x80]];

/// The braille character with dots `bits`, written into `out` (no allocation per cell).
fn braille(bits: u8, out: &mut [u8; 4]) -> &str {
    char::from_u32(0x2800 + u32::from(bits))
        .unwrap_or(' ')
        .encode_utf8(out)
}

/// The dot row (0 at the top) of score `p` on a plot `dots` dots high.
fn dot_row(p: f32, dots: u16) -> u16 {
    let max = f32::from(dots.saturating_sub(1));
    ((1.0 - p.clamp(0.0, 1.0)) * max).round() as u16
}

/// The cell row (0 at the top) of the tau line in a plot `rows` cells high.
pub(crate) fn tau_cell_row(tau: f32, rows: u16) -> u16 {
    dot_row(tau, rows * 4) / 4
}

/// Draws p_t, the tau line and the switch marks into `area` (the plot only, no labels).
pub(crate) fn render_plot(plot: &ScorePlot, area: Rect, buf: &mut Buffer) {
    let (w, h) = (area.width, area.height);
    if w == 0 || h == 0 {
        return;
    }
    let dots = h * 4;
    let cells = usize::from(w) * usize::from(h);
    let mut curve = vec![0u8; cells];
    let mut low = vec![false; cells];
    let cell = |x: u16, y: u16| usize::from(y / 4) * usize::from(w) + usize::from(x / 2);
    let tau_y = dot_row(plot.tau, dots);
    let mut previous: Option<DotColumn> = None;
    for (x, column) in plot.columns.iter().take(usize::from(w) * 2).enumerate() {
        let x = x as u16;
        let Some(c) = *column else {
            previous = None;
            continue;
        };
        let (mut top, mut bottom) = (dot_row(c.hi, dots), dot_row(c.lo, dots));
        // Join the line to where the previous column left off.
        if let Some(p) = previous {
            let joined = dot_row(p.last, dots);
            let first = dot_row(c.first, dots);
            top = top.min(joined.min(first));
            bottom = bottom.max(joined.max(first));
        }
        for y in top..=bottom {
            curve[cell(x, y)] |= DOT_BITS[usize::from(y % 4)][usize::from(x % 2)];
            // A cell with a dot under the tau line shows the warning colour.
            low[cell(x, y)] |= y > tau_y;
        }
        previous = Some(c);
    }
    let tau_bits = DOT_BITS[usize::from(tau_y % 4)][0] | DOT_BITS[usize::from(tau_y % 4)][1];
    let mut utf8 = [0u8; 4];
    for row in 0..h {
        for col in 0..w {
            let i = usize::from(row) * usize::from(w) + usize::from(col);
            let target = &mut buf[(area.x + col, area.y + row)];
            if curve[i] != 0 {
                let colour = if low[i] { LOW_COLOR } else { plot.line };
                target
                    .set_symbol(braille(curve[i], &mut utf8))
                    .set_style(Style::default().fg(colour));
            } else if row == tau_y / 4 && col < plot.tau_span {
                target
                    .set_symbol(braille(tau_bits, &mut utf8))
                    .set_style(Style::default().fg(TAU_COLOR));
            } else {
                target.set_symbol(" ").set_style(Style::default());
            }
        }
    }
    for &col in plot.switches.iter().filter(|c| **c < w) {
        buf[(area.x + col, area.y + tau_y / 4)]
            .set_symbol(SWITCH_MARK)
            .set_style(
                Style::default()
                    .fg(Color::White)
                    .add_modifier(Modifier::BOLD),
            );
    }
}

/// The colour of subgoal `index`'s band.
pub(crate) fn band_style(index: usize) -> Style {
    Style::default()
        .bg(PALETTE[index % PALETTE.len()])
        .fg(Color::Black)
}

/// Draws a row of subgoal bands at (`x`, `y`): `bands[col]` is the subgoal shown in cell column
/// `col` (`None`: nothing there). Each band starts with its 1-based number and `text(index)`,
/// clipped to the band; `style(index)` colours it.
pub(crate) fn render_bands(
    bands: &[Option<usize>],
    x: u16,
    y: u16,
    text: &dyn Fn(usize) -> String,
    style: &dyn Fn(usize) -> Style,
    buf: &mut Buffer,
) {
    let mut starts: Vec<(usize, usize)> = Vec::new();
    for (col, band) in bands.iter().enumerate() {
        let Some(seg) = *band else { continue };
        let cx = x + col as u16;
        buf[(cx, y)].set_symbol(" ").set_style(style(seg));
        let continues = col > 0 && bands[col - 1] == Some(seg);
        if !continues {
            starts.push((col, seg));
        }
    }
    for &(col, seg) in &starts {
        let room = bands[col..].iter().take_while(|b| **b == Some(seg)).count();
        let label: String = format!("{} {}", seg + 1, text(seg))
            .chars()
            .take(room)
            .collect();
        buf.set_stringn(x + col as u16, y, &label, room, style(seg));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn draw(plot: &ScorePlot, w: u16, h: u16) -> Buffer {
        let mut buf = Buffer::empty(Rect::new(0, 0, w, h));
        render_plot(plot, Rect::new(0, 0, w, h), &mut buf);
        buf
    }

    #[test]
    fn a_dip_under_tau_is_a_red_line_and_the_switch_is_marked_on_tau() {
        // 5 cells × 2 rows = 10 × 8 dots; 0.9 is dot row 1, 0.0 dot row 7, tau 0.5 dot row 4
        // (the top dots of cell row 1). Dot columns 8 and 9 have no score.
        let mut columns: Vec<Option<DotColumn>> = vec![DotColumn::of([0.9]); 8];
        columns[5] = DotColumn::of([0.0]);
        let mut plot = ScorePlot {
            columns: &columns,
            tau: 0.5,
            switches: &[],
            tau_span: 5,
            line: Color::Green,
        };
        let buf = draw(&plot, 5, 2);
        assert_eq!(buf[(0, 0)].symbol(), "⠒", "two flat dots on dot row 1");
        assert_eq!(buf[(0, 0)].fg, Color::Green);
        assert_eq!(buf[(0, 1)].symbol(), "⠉", "tau where no curve is");
        assert_eq!(buf[(0, 1)].fg, TAU_COLOR);
        // The fall (right dot column of cell 2) and the rise (left one of cell 3), joined.
        assert_eq!(
            buf[(2, 0)].symbol(),
            "⢲",
            "0.9, then the fall from dot row 1"
        );
        assert_eq!(buf[(2, 1)].symbol(), "⢸");
        assert_eq!(buf[(2, 1)].fg, LOW_COLOR, "dots under tau are red");
        assert_eq!(buf[(3, 1)].fg, LOW_COLOR);
        assert_eq!(buf[(2, 0)].fg, Color::Green, "the part above tau is not");
        assert_eq!((buf[(4, 0)].symbol(), buf[(4, 1)].symbol()), (" ", "⠉"));

        plot.switches = &[2, 9];
        let buf = draw(&plot, 5, 2);
        assert_eq!(
            buf[(2, 1)].symbol(),
            SWITCH_MARK,
            "the switch sits on the tau line"
        );
        assert_eq!(buf[(2, 1)].fg, Color::White);
    }

    #[test]
    fn a_zoomed_out_column_keeps_its_lowest_score() {
        let c = DotColumn::of([0.9, 0.05, 0.9, f32::NAN]).unwrap();
        assert_eq!((c.lo, c.hi, c.first, c.last), (0.05, 0.9, 0.9, 0.9));
        assert!(DotColumn::of([f32::NAN]).is_none());
        let columns = [Some(c)];
        let plot = ScorePlot {
            columns: &columns,
            tau: 0.2,
            switches: &[],
            tau_span: 1,
            line: Color::White,
        };
        let buf = draw(&plot, 1, 2);
        // A full-height stroke from 0.9 down to 0.05 in the left dot column.
        assert_eq!(buf[(0, 0)].symbol(), "⡆");
        assert_eq!(buf[(0, 1)].symbol(), "⡇");
        assert_eq!(buf[(0, 1)].fg, LOW_COLOR);
    }

    #[test]
    fn bands_are_numbered_and_clipped_to_their_width() {
        let mut buf = Buffer::empty(Rect::new(0, 0, 10, 1));
        let mut bands = [None; 10];
        bands[..3].fill(Some(0));
        bands[3..6].fill(Some(1));
        let texts = ["grasp", "lift"];
        render_bands(
            &bands,
            0,
            0,
            &|i| texts[i].to_owned(),
            &band_style,
            &mut buf,
        );
        let row: String = (0..10).map(|x| buf[(x, 0)].symbol().to_owned()).collect();
        assert_eq!(row, "1 g2 l    ");
        assert_eq!(buf[(4, 0)].bg, PALETTE[1]);
        assert_eq!(buf[(6, 0)].bg, Color::Reset);
    }
}
