//! Drawing the app: the panes of `sadp-panes` over the app's screen state.

use ratatui::buffer::Buffer;
use ratatui::layout::Rect;

use crate::state::AppState;

/// Default size of headless snapshots (columns × rows).
pub(crate) const SNAPSHOT_SIZE: (u16, u16) = (100, 30);

/// Draws the whole screen into `buf`.
pub(crate) fn draw(app: &AppState, area: Rect, buf: &mut Buffer) {
    sadp_panes::screen::render(&app.ui, area, buf);
}

/// The screen as text, at a fixed size.
pub(crate) fn screen_text(app: &AppState, (w, h): (u16, u16)) -> String {
    let area = Rect::new(0, 0, w, h);
    let mut buf = Buffer::empty(area);
    draw(app, area, &mut buf);
    sadp_panes::buffer_to_text(&buf)
}
