//! `AppState::update`: the one place user actions change state, and `AppState::on_event`, the
//! one place worker reports do. Keyboard, gamepad and scripts arrive as [`Action`]s, routed by
//! [`Action::scope`] to one handler per screen (a module each); worker reports arrive as
//! [`Event`]s (events.rs). Side effects go to the workers as commands.

mod annotate;
mod episodes;
mod events;
mod global;
mod log;
mod perception;
#[cfg(test)]
mod perception_tests;
mod plan;
mod queue;
mod rollout;
#[cfg(test)]
mod takeover_tests;
mod teleop;
#[cfg(test)]
mod tests;

use anyhow::Result;

use sadp_panes::Screen;

use crate::action::{Action, Scope};
use crate::report::Report;
use crate::state::AppState;
use crate::workers::io::IoCmd;

impl AppState {
    /// Applies one action; may return a follow-up action.
    pub(crate) fn update(&mut self, action: Action) -> Result<Option<Action>> {
        let follow = match action.scope() {
            Scope::Global => self.update_global(action),
            Scope::Input => self.update_input(action),
            Scope::Log => self.update_log(action),
            Scope::Plan => self.update_plan(action),
            Scope::Rollout => self.update_rollout(action),
            Scope::Teleop => self.update_teleop(action),
            Scope::Episodes => self.update_episodes(action),
            Scope::Annotate => self.update_annotate(action),
            Scope::Queue => self.update_queue(action),
            Scope::Perception => self.update_perception(action),
        };
        self.refresh_help();
        Ok(follow)
    }

    /// Handles a worker report (and the actions it leads to).
    pub(crate) fn report(&mut self, report: Report) -> Result<()> {
        if report.done {
            self.pending = self.pending.saturating_sub(1);
        }
        let mut next = self.on_event(report.event);
        self.refresh_help();
        while let Some(a) = next {
            next = self.update(a)?;
        }
        if self.exit_on_idle.is_some() && self.pending == 0 {
            self.quit = true;
        }
        Ok(())
    }

    /// What a newly shown screen loads.
    fn on_screen_change(&mut self) -> Option<Action> {
        match self.ui.screen {
            Screen::Episodes => Some(Action::RefreshEpisodes),
            Screen::Queue => {
                self.io(IoCmd::ListQueue);
                None
            }
            Screen::Perception => Some(Action::CaptureClusters),
            _ => None,
        }
    }
}

/// The answer of a handler to an action of another scope (never happens: [`Action::scope`]
/// routes every action to exactly one handler, and each handler matches its scope's actions).
/// Debug builds panic; a release build ignores the action.
fn misrouted(action: &Action) -> Option<Action> {
    if cfg!(debug_assertions) {
        panic!("{action:?} was routed to the wrong handler");
    }
    None
}
