//! The label editor of one episode: the current set, undo / redo stacks, the cursor, and what
//! has changed since the last save.
//!
//! The editor never touches the store. When [`Editor::save_request`] returns a [`SaveRequest`], the
//! app writes `labels` as a new label revision with `reason` and calls nothing else.

use sadp_core::LabelSet;

use crate::{Applied, Edit, EditError};

/// What the app should save as a new label revision.
#[derive(Debug, Clone, PartialEq)]
pub struct SaveRequest {
    pub labels: LabelSet,
    /// The edits since the last save, in order, separated by `; `.
    pub reason: String,
}

/// Label editor for one episode. The set it holds is always valid.
#[derive(Debug, Clone, PartialEq)]
pub struct Editor {
    labels: LabelSet,
    saved: LabelSet,
    scores: Vec<Option<f32>>,
    undo: Vec<Applied>,
    redo: Vec<Applied>,
    cursor: u32,
    pending: Vec<String>,
}

impl Editor {
    /// An editor on `labels` (as last saved) with the episode's predicted scores per frame (empty
    /// or `None` entries where the episode has none).
    pub fn new(labels: LabelSet, scores: Vec<Option<f32>>) -> Self {
        Self {
            saved: labels.clone(),
            labels,
            scores,
            undo: Vec::new(),
            redo: Vec::new(),
            cursor: 0,
            pending: Vec::new(),
        }
    }

    /// The current label set.
    pub fn labels(&self) -> &LabelSet {
        &self.labels
    }

    /// Predicted `p_t` per frame (`None` where the frame has no prediction).
    pub fn scores(&self) -> &[Option<f32>] {
        &self.scores
    }

    /// Replaces the predicted scores (e.g. after a `--predict` run); labels are unchanged.
    pub fn set_scores(&mut self, scores: Vec<Option<f32>>) {
        self.scores = scores;
    }

    /// The cursor frame.
    pub fn cursor(&self) -> u32 {
        self.cursor
    }

    /// Moves the cursor, clamped to the episode's frames.
    pub fn set_cursor(&mut self, frame: u32) {
        self.cursor = frame.min(self.labels.n_frames() - 1);
    }

    /// Moves the cursor by `delta` frames, clamped.
    pub fn move_cursor(&mut self, delta: i64) {
        let to = (i64::from(self.cursor) + delta).max(0);
        self.set_cursor(u32::try_from(to).unwrap_or(u32::MAX));
    }

    /// Index of the segment under the cursor.
    pub fn current_segment(&self) -> usize {
        self.labels.segment_of(self.cursor).unwrap_or(0)
    }

    /// Whether the labels differ from the last saved ones.
    pub fn is_dirty(&self) -> bool {
        self.labels != self.saved
    }

    /// Number of edits that can be undone / redone.
    pub fn history(&self) -> (usize, usize) {
        (self.undo.len(), self.redo.len())
    }

    /// Applies an edit. A refused edit changes nothing (labels, stacks, cursor) and says why.
    pub fn apply(&mut self, edit: Edit) -> Result<String, EditError> {
        let applied = edit.apply(&self.labels, &self.scores)?;
        self.labels = applied.labels.clone();
        self.note(applied.reason.clone());
        let reason = applied.reason.clone();
        self.undo.push(applied);
        self.redo.clear();
        Ok(reason)
    }

    /// Undoes the last edit.
    pub fn undo(&mut self) -> Result<String, EditError> {
        let applied = self.undo.pop().ok_or(EditError::NothingTo("undo"))?;
        match applied.inverse.apply(&self.labels, &self.scores) {
            Ok(back) => {
                self.labels = back.labels;
                let reason = format!("undo {}", applied.reason);
                self.note(reason.clone());
                self.redo.push(applied);
                Ok(reason)
            }
            Err(e) => {
                self.undo.push(applied);
                Err(e)
            }
        }
    }

    /// Redoes the last undone edit.
    pub fn redo(&mut self) -> Result<String, EditError> {
        let applied = self.redo.pop().ok_or(EditError::NothingTo("redo"))?;
        match applied.edit.apply(&self.labels, &self.scores) {
            Ok(again) => {
                self.labels = again.labels.clone();
                let reason = format!("redo {}", applied.reason);
                self.note(reason.clone());
                self.undo.push(again);
                Ok(reason)
            }
            Err(e) => {
                self.redo.push(applied);
                Err(e)
            }
        }
    }

    /// What to save, if anything changed since the last save. The app writes it as a store
    /// revision and then calls [`Editor::mark_saved`]; if the write fails, the editor stays dirty.
    pub fn save_request(&self) -> Option<SaveRequest> {
        self.is_dirty().then(|| SaveRequest {
            labels: self.labels.clone(),
            reason: self.pending.join("; "),
        })
    }

    /// Records that `labels` (from a [`SaveRequest`]) were saved. Edits made since the request
    /// keep the editor dirty.
    pub fn mark_saved(&mut self, labels: &LabelSet) {
        self.saved = labels.clone();
        if self.labels == self.saved {
            self.pending.clear();
        }
    }

    // Convenience operations on the cursor.

    /// Moves boundary `b` by `delta` frames.
    pub fn move_boundary_by(&mut self, b: usize, delta: i64) -> Result<String, EditError> {
        let seg = self
            .labels
            .segments()
            .get(b)
            .ok_or_else(|| EditError::Refused(format!("boundary {b} does not exist")))?;
        let to = i64::from(seg.last) + delta;
        let to = u32::try_from(to).map_err(|_| {
            EditError::Refused(format!(
                "boundary {b} at frame {} cannot move by {delta} frames",
                seg.last
            ))
        })?;
        self.apply(Edit::MoveBoundary { boundary: b, to })
    }

    /// Moves boundary `b` to the cursor.
    pub fn move_boundary_to_cursor(&mut self, b: usize) -> Result<String, EditError> {
        self.apply(Edit::MoveBoundary {
            boundary: b,
            to: self.cursor,
        })
    }

    /// Splits the segment under the cursor after the cursor frame; the new part gets `text`.
    pub fn split_at_cursor(&mut self, text: &str) -> Result<String, EditError> {
        self.apply(Edit::Split {
            segment: self.current_segment(),
            at: self.cursor,
            text: text.to_owned(),
        })
    }

    /// The first boundary (segment end, excluding the episode's last frame) after the cursor.
    pub fn next_boundary(&self) -> Option<u32> {
        let n = self.labels.n_frames();
        self.labels
            .segments()
            .iter()
            .map(|s| s.last)
            .find(|&f| f > self.cursor && f + 1 < n)
    }

    /// The last boundary before the cursor.
    pub fn previous_boundary(&self) -> Option<u32> {
        let n = self.labels.n_frames();
        self.labels
            .segments()
            .iter()
            .rev()
            .map(|s| s.last)
            .find(|&f| f < self.cursor && f + 1 < n)
    }

    /// The first frame after the cursor where prediction (`p_t < tau`) and label (`y = 0`)
    /// disagree.
    pub fn next_disagreement(&self, tau: f32) -> Option<u32> {
        let y = self.labels.continuation();
        (self.cursor + 1..self.labels.n_frames()).find(|&f| {
            match self.scores.get(f as usize).copied().flatten() {
                Some(p) => (p < tau) != (y[f as usize] == 0),
                None => false,
            }
        })
    }

    fn note(&mut self, reason: String) {
        if self.labels == self.saved {
            self.pending.clear();
        } else {
            self.pending.push(reason);
        }
    }
}
