//! The annotation screen: the open episode's subgoal boundaries and texts, edited through the
//! annotate crate's invertible `Edit`s (undo / redo), saved as a new label revision.

use anyhow::Result;

use super::misrouted;
use crate::action::Action;
use crate::state::AppState;
use crate::workers::io::IoCmd;

impl AppState {
    pub(super) fn update_annotate(&mut self, action: Action) -> Option<Action> {
        match action {
            Action::Cursor(d) => {
                self.with_editor(|e| {
                    e.move_cursor(d);
                    Ok(String::new())
                });
            }
            Action::BoundaryNext | Action::BoundaryPrev => {
                let n = self.ui.annotation.segments.len();
                let b = self.ui.annotation.selected;
                self.ui.annotation.selected = if action == Action::BoundaryNext {
                    (b + 1).min(n.saturating_sub(2))
                } else {
                    b.saturating_sub(1)
                };
                self.sync_editor();
            }
            Action::BoundaryMove(b, d) => {
                if b == 0 {
                    self.error("boundary_move: boundaries are numbered from 1");
                } else {
                    self.ui.annotation.selected = b - 1;
                    self.with_editor(|e| e.move_boundary_by(b - 1, d).map_err(Into::into));
                }
            }
            Action::BoundaryNudge(d) => {
                let b = self.ui.annotation.selected;
                self.with_editor(|e| e.move_boundary_by(b, d).map_err(Into::into));
            }
            Action::BoundaryToCursor => {
                let b = self.ui.annotation.selected;
                self.with_editor(|e| e.move_boundary_to_cursor(b).map_err(Into::into));
            }
            Action::RenameSegment(i, text) => {
                if i == 0 {
                    self.error("rename_segment: segments are numbered from 1");
                } else {
                    self.with_editor(|e| {
                        e.apply(sadp_labels::Edit::Rename {
                            segment: i - 1,
                            text: text.clone(),
                        })
                        .map_err(Into::into)
                    });
                }
            }
            Action::Undo => self.with_editor(|e| e.undo().map_err(Into::into)),
            Action::Redo => self.with_editor(|e| e.redo().map_err(Into::into)),
            Action::LabelsSave => {
                match self
                    .editor
                    .as_ref()
                    .map(|(id, e)| (id.clone(), e.save_request()))
                {
                    Some((id, Some(req))) => self.io(IoCmd::SaveLabels(id, req.labels, req.reason)),
                    Some((_, None)) => self.info("labels unchanged; nothing to save"),
                    None => self.warn("no episode open"),
                }
            }
            other => return misrouted(&other),
        }
        None
    }

    fn with_editor(&mut self, f: impl FnOnce(&mut sadp_labels::Editor) -> Result<String>) {
        let Some((_, editor)) = self.editor.as_mut() else {
            self.warn("no episode open: open one from the episode list");
            return;
        };
        match f(editor) {
            Ok(msg) => {
                if !msg.is_empty() {
                    self.info(msg);
                }
            }
            Err(e) => self.error(format!("{e:#}")),
        }
        self.sync_editor();
    }

    /// Mirrors the open episode's editor into the annotation pane and the timeline.
    pub(crate) fn sync_editor(&mut self) {
        let Some((_, editor)) = self.editor.as_ref() else {
            return;
        };
        let labels = editor.labels();
        let a = &mut self.ui.annotation;
        a.n_frames = labels.n_frames();
        a.segments = labels
            .segments()
            .iter()
            .map(|s| sadp_panes::annotation::SegmentRow {
                text: s.text.clone(),
                first: s.first,
                last: s.last,
            })
            .collect();
        a.cursor = editor.cursor();
        a.dirty = editor.is_dirty();
        a.selected = a.selected.min(a.segments.len().saturating_sub(2));
        let mut timeline = sadp_panes::timeline::TimelineState::new(
            a.episode.clone(),
            editor.clone(),
            self.ui.rollout.tau,
        );
        timeline.selected = a.selected;
        timeline.operator = a.operator.clone();
        self.ui.timeline = Some(timeline);
    }
}
