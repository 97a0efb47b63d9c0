//! The event log view: open over any screen, scrolled by message, filtered to the errors. The
//! log itself is filled by `AppState::info` / `warn` / `error`.

use super::misrouted;
use crate::action::Action;
use crate::state::AppState;

/// How many messages PgUp / PgDn move.
const PAGE: usize = 10;

impl AppState {
    pub(super) fn update_log(&mut self, action: Action) -> Option<Action> {
        let (w, h) = self.screen_size;
        // Further up than the oldest message at the top of the view changes nothing: each key
        // moves what is seen.
        let last =
            sadp_panes::screen::log_max_back(&self.ui, ratatui::layout::Rect::new(0, 0, w, h));
        let view = &mut self.ui.log_view;
        match action {
            Action::CloseLog => self.set_log_open(false),
            Action::LogUp => view.back = (view.back + 1).min(last),
            Action::LogDown => view.back = view.back.saturating_sub(1),
            Action::LogPageUp => view.back = (view.back + PAGE).min(last),
            Action::LogPageDown => view.back = view.back.saturating_sub(PAGE),
            Action::LogHome => view.back = last,
            Action::LogEnd => view.back = 0,
            Action::LogErrorsOnly => {
                view.errors_only = !view.errors_only;
                view.back = 0;
            }
            other => return misrouted(&other),
        }
        None
    }

    /// Opens (at the newest message, everything shown) or closes the event log.
    pub(super) fn set_log_open(&mut self, open: bool) {
        self.ui.log_view = sadp_panes::event_log::LogView {
            open,
            ..Default::default()
        };
        self.refresh_log_hint();
    }
}
