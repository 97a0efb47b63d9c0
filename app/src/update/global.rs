//! Global actions (quit, screens, snapshots, the status line, the event log) and text input.

use sadp_panes::Screen;

use super::misrouted;
use crate::action::Action;
use crate::state::{AppState, InputTarget};

impl AppState {
    pub(super) fn update_global(&mut self, action: Action) -> Option<Action> {
        match action {
            Action::Quit => {
                // Quitting never leaves a run unsupervised: the arm stops first.
                if self.running() {
                    let _ = self.estop();
                }
                self.quit = true;
                None
            }
            Action::Screen(s) => {
                self.ui.screen = s;
                self.on_screen_change()
            }
            Action::NextScreen | Action::PrevScreen => {
                let all = Screen::ALL;
                let i = all.iter().position(|s| *s == self.ui.screen).unwrap_or(0);
                let n = all.len();
                let j = if action == Action::NextScreen {
                    (i + 1) % n
                } else {
                    (i + n - 1) % n
                };
                self.ui.screen = all[j];
                self.on_screen_change()
            }
            Action::Snapshot(name) => {
                self.snapshot = Some(name);
                None
            }
            Action::Dismiss => {
                self.ui.status.message = None;
                None
            }
            Action::ToggleLog => {
                self.set_log_open(!self.ui.log_view.open);
                None
            }
            Action::Resize(w, h) => {
                self.screen_size = (w, h);
                None
            }
            other => misrouted(&other),
        }
    }

    /// A termination signal: the arm stops (the signal thread has already called the stop
    /// handle; this records it and ends the run), the open episode is closed and registered,
    /// and the app quits once the workers have answered.
    pub(super) fn on_signal(&mut self, name: String) {
        if self.exit_on_idle.is_some() {
            return;
        }
        self.exit_on_idle = Some(name.clone());
        let confirmed = self.estop();
        if self.recording.is_some() {
            self.finish_episode(None);
        }
        // An unconfirmed stop stays on screen as the error it is.
        if confirmed {
            self.warn(format!(
                "{name}: arm stopped; saving the open episode, then exiting"
            ));
        }
        if self.pending == 0 {
            self.quit = true;
        }
    }

    pub(super) fn update_input(&mut self, action: Action) -> Option<Action> {
        match action {
            Action::InputChar(c) => {
                if let Some(buf) = self.input_buffer() {
                    buf.push(c);
                }
                None
            }
            Action::InputBackspace => {
                if let Some(buf) = self.input_buffer() {
                    buf.pop();
                }
                None
            }
            Action::InputCancel => {
                if let Some(InputTarget::Reword(_)) = self.input {
                    self.ui.plan.editing = None;
                }
                self.end_input();
                None
            }
            Action::InputSubmit => self.submit_input(),
            other => misrouted(&other),
        }
    }

    fn input_buffer(&mut self) -> Option<&mut String> {
        match self.input? {
            InputTarget::Task => Some(&mut self.ui.task.input),
            InputTarget::Reword(_) => self.ui.plan.editing.as_mut(),
            InputTarget::Filter => Some(&mut self.ui.episodes.filter),
        }
    }

    fn end_input(&mut self) {
        self.input = None;
        self.ui.task.editing = false;
        self.ui.episodes.filter_editing = false;
    }

    fn submit_input(&mut self) -> Option<Action> {
        let target = self.input;
        self.end_input();
        match target? {
            InputTarget::Task => Some(Action::Plan),
            InputTarget::Reword(i) => {
                let text = self.ui.plan.editing.take().unwrap_or_default();
                Some(Action::PlanReword(i + 1, text))
            }
            InputTarget::Filter => None,
        }
    }
}
