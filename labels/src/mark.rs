//! Keyboard-only quick marking, MimicGen style: while the episode plays back, the operator presses
//! a key (space) on the last frame of each subgoal; the last subgoal ends on the episode's last
//! frame, so `k` subgoals need `k - 1` marks. The count is checked before the labels are built.

use sadp_core::{LabelSet, Segment};

use crate::{Edit, EditError};

/// A marking pass over one episode with the plan's subgoal texts.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct QuickMark {
    texts: Vec<String>,
    n_frames: u32,
    marks: Vec<u32>,
}

impl QuickMark {
    /// Starts a pass for `texts` (in plan order) over `n_frames` frames.
    pub fn new(texts: Vec<String>, n_frames: u32) -> Result<Self, EditError> {
        if texts.is_empty() {
            return Err(EditError::refused(
                "quick marking needs at least one subgoal",
            ));
        }
        if texts.len() as u64 > u64::from(n_frames) {
            return Err(EditError::refused(format!(
                "{} subgoals cannot fit in {n_frames} frames",
                texts.len()
            )));
        }
        if let Some(i) = texts.iter().position(|t| t.trim().is_empty()) {
            return Err(EditError::refused(format!("subgoal text {i} is empty")));
        }
        Ok(Self {
            texts,
            n_frames,
            marks: Vec::new(),
        })
    }

    /// Marks `frame` as the last frame of the subgoal being marked.
    pub fn mark(&mut self, frame: u32) -> Result<(), EditError> {
        if self.is_complete() {
            return Err(EditError::refused(format!(
                "all {} subgoal ends are marked (the last subgoal ends on the last frame)",
                self.expected()
            )));
        }
        let earliest = self.marks.last().map_or(0, |m| m + 1);
        // Every later subgoal needs at least one frame of its own.
        let remaining = (self.texts.len() - self.marks.len() - 1) as u32;
        let latest = self.n_frames - 1 - remaining;
        if frame < earliest || frame > latest {
            return Err(EditError::refused(format!(
                "the end of {:?} must be within frames {earliest}..={latest}; frame {frame} is \
                 outside",
                self.texts[self.marks.len()]
            )));
        }
        self.marks.push(frame);
        Ok(())
    }

    /// Removes the last mark (if any).
    pub fn unmark(&mut self) -> Option<u32> {
        self.marks.pop()
    }

    /// Clears all marks (MimicGen's `r`: repeat the pass).
    pub fn clear(&mut self) {
        self.marks.clear();
    }

    /// The marks so far.
    pub fn marks(&self) -> &[u32] {
        &self.marks
    }

    /// Index of the subgoal whose end is marked next.
    pub fn current(&self) -> usize {
        self.marks.len()
    }

    /// The text of the subgoal whose end is marked next.
    pub fn current_text(&self) -> &str {
        &self.texts[self.marks.len().min(self.texts.len() - 1)]
    }

    /// Number of marks a complete pass has.
    pub fn expected(&self) -> usize {
        self.texts.len() - 1
    }

    /// Whether every subgoal end is marked.
    pub fn is_complete(&self) -> bool {
        self.marks.len() == self.expected()
    }

    /// The label set of a complete pass.
    pub fn labels(&self) -> Result<LabelSet, EditError> {
        if !self.is_complete() {
            return Err(EditError::refused(format!(
                "{} of {} subgoal ends marked",
                self.marks.len(),
                self.expected()
            )));
        }
        let mut first = 0;
        let ends = self.marks.iter().copied().chain([self.n_frames - 1]);
        let segments = ends
            .zip(&self.texts)
            .map(|(last, text)| {
                let s = Segment::new(text.clone(), first, last);
                first = last + 1;
                s
            })
            .collect();
        LabelSet::new(self.n_frames, segments).map_err(EditError::Invalid)
    }

    /// The edit that applies a complete pass in an [`crate::Editor`] (undoable as one step).
    pub fn into_edit(self) -> Result<Edit, EditError> {
        Ok(Edit::Replace {
            labels: self.labels()?,
        })
    }
}
