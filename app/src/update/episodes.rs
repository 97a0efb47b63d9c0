//! The episode list: refresh, select, filter, open for annotation, review and queue.

use sadp_panes::Screen;

use super::misrouted;
use crate::action::Action;
use crate::state::{AppState, InputTarget};
use crate::workers::io::IoCmd;

impl AppState {
    pub(super) fn update_episodes(&mut self, action: Action) -> Option<Action> {
        match action {
            Action::RefreshEpisodes => {
                self.io(IoCmd::List);
                None
            }
            Action::EpisodeUp | Action::EpisodeDown => {
                let visible = self.ui.episodes.visible();
                let pos = visible.iter().position(|&i| i == self.ui.episodes.selected);
                let next = match (pos, action == Action::EpisodeUp) {
                    (Some(p), true) => p.saturating_sub(1),
                    (Some(p), false) => (p + 1).min(visible.len().saturating_sub(1)),
                    (None, _) => 0,
                };
                if let Some(&i) = visible.get(next) {
                    self.ui.episodes.selected = i;
                }
                None
            }
            Action::OpenEpisode(which) => {
                self.io(IoCmd::Open(which));
                None
            }
            Action::OpenSelected => match self.selected_episode() {
                Some(id) => Some(Action::OpenEpisode(id)),
                None => {
                    self.warn("no episode selected");
                    None
                }
            },
            Action::EditFilter => {
                self.input = Some(InputTarget::Filter);
                self.ui.episodes.filter_editing = true;
                None
            }
            Action::Filter(f) => {
                self.ui.episodes.filter = f;
                None
            }
            Action::EpisodeAccept
            | Action::EpisodeReject
            | Action::EpisodeSuccess(_)
            | Action::QueueEpisode => {
                let Some(id) = self.target_episode() else {
                    self.warn("no episode selected or open");
                    return None;
                };
                self.io(match action {
                    Action::EpisodeAccept => IoCmd::Review(id, true),
                    Action::EpisodeReject => IoCmd::Review(id, false),
                    Action::EpisodeSuccess(success) => IoCmd::SetSuccess(id, success),
                    _ => IoCmd::Queue(id),
                });
                None
            }
            other => misrouted(&other),
        }
    }

    fn selected_episode(&self) -> Option<String> {
        self.ui
            .episodes
            .rows
            .get(self.ui.episodes.selected)
            .map(|r| r.id.clone())
    }

    /// The episode an accept / reject / queue applies to: the open one on the annotation screen,
    /// else the selected one.
    fn target_episode(&self) -> Option<String> {
        if self.ui.screen == Screen::Annotate
            && let Some((id, _)) = &self.editor
        {
            return Some(id.clone());
        }
        self.selected_episode()
    }
}
