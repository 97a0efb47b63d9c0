//! Edit operations on a [`LabelSet`], each with an exact inverse.
//!
//! Boundary `i` is the last frame of segment `i` (its `y = 0` frame); moving it moves the first
//! frame of segment `i + 1` with it. The last segment always ends on the episode's last frame, so
//! a set of `k` segments has `k - 1` movable boundaries. Every edit builds the new segment list and
//! passes it through [`LabelSet::new`], so an edit can never produce an invalid set: it is refused
//! with an [`EditError`] and the set is left as it was.

use sadp_core::{LabelSet, Segment};
use serde::{Deserialize, Serialize};

use crate::EditError;

/// One edit of a label set. Frames are absolute episode frame indices.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "op", rename_all = "snake_case")]
#[non_exhaustive]
pub enum Edit {
    /// Boundary `boundary` (the last frame of segment `boundary`) moves to frame `to`.
    MoveBoundary { boundary: usize, to: u32 },
    /// Segment `segment` ends at frame `at`; frames `at + 1 ..= last` become a new segment
    /// `segment + 1` with `text` (MimicGen marking: the cursor frame ends the current subgoal).
    Split {
        segment: usize,
        at: u32,
        text: String,
    },
    /// Segments `first` and `first + 1` become one segment with the text of `first`.
    Merge { first: usize },
    /// Segment `segment` gets `text`.
    Rename { segment: usize, text: String },
    /// A new segment with `text` is inserted before segment `index`, taking that segment's
    /// frames from its start through `last`.
    Insert {
        index: usize,
        last: u32,
        text: String,
    },
    /// Segment `index` is removed; its frames go to the next segment (to the previous one when it
    /// is the last segment).
    Delete { index: usize },
    /// Boundary `boundary` moves to the first frame of segments `boundary`..`boundary + 1` whose
    /// predicted continuation score is below `tau` (resolved into a [`Edit::MoveBoundary`]).
    SnapBoundary { boundary: usize, tau: f32 },
    /// The whole set is replaced (quick marking, restoring a revision).
    Replace { labels: LabelSet },
}

/// A successfully applied edit: the new set, the edit as recorded (snaps resolved to moves) and
/// the edit that undoes it.
#[derive(Debug, Clone, PartialEq)]
pub struct Applied {
    pub labels: LabelSet,
    pub edit: Edit,
    pub inverse: Edit,
    /// What the edit did, in words (the store revision's reason).
    pub reason: String,
}

impl Edit {
    /// Applies the edit to `set`. `scores` are the predicted `p_t` per frame (needed only by
    /// [`Edit::SnapBoundary`]; `None` entries never count as below tau).
    pub fn apply(&self, set: &LabelSet, scores: &[Option<f32>]) -> Result<Applied, EditError> {
        let segs = set.segments();
        let n = set.n_frames();
        let (new, inverse) = match self {
            Self::MoveBoundary { boundary, to } => {
                let b = check_boundary(set, *boundary)?;
                let (lo, hi) = (segs[b].first, segs[b + 1].last);
                if *to < lo || *to >= hi {
                    return Err(EditError::refused(format!(
                        "boundary {b} can move within frames {lo}..={} (segment {b} starts at \
                         {lo}, segment {} ends at {hi}); frame {to} is outside",
                        hi.saturating_sub(1),
                        b + 1
                    )));
                }
                let old = segs[b].last;
                let mut v = segs.to_vec();
                v[b].last = *to;
                v[b + 1].first = to + 1;
                (
                    v,
                    Self::MoveBoundary {
                        boundary: b,
                        to: old,
                    },
                )
            }
            Self::Split { segment, at, text } => {
                let s = check_segment(set, *segment)?;
                check_text(text)?;
                let seg = &segs[s];
                if *at < seg.first || *at >= seg.last {
                    return Err(EditError::refused(format!(
                        "segment {s} (frames {}..={}) can be split at frames {}..={}; frame {at} \
                         would leave an empty segment",
                        seg.first,
                        seg.last,
                        seg.first,
                        seg.last.saturating_sub(1)
                    )));
                }
                let mut v = segs.to_vec();
                v[s].last = *at;
                v.insert(s + 1, Segment::new(text.clone(), at + 1, seg.last));
                (v, Self::Merge { first: s })
            }
            Self::Merge { first } => {
                let b = check_boundary(set, *first)?;
                let mut v = segs.to_vec();
                let second = v.remove(b + 1);
                v[b].last = second.last;
                let inverse = Self::Split {
                    segment: b,
                    at: segs[b].last,
                    text: second.text,
                };
                (v, inverse)
            }
            Self::Rename { segment, text } => {
                let s = check_segment(set, *segment)?;
                check_text(text)?;
                let mut v = segs.to_vec();
                let old = std::mem::replace(&mut v[s].text, text.clone());
                (
                    v,
                    Self::Rename {
                        segment: s,
                        text: old,
                    },
                )
            }
            Self::Insert { index, last, text } => {
                let s = check_segment(set, *index)?;
                check_text(text)?;
                let seg = &segs[s];
                if *last < seg.first || *last >= seg.last {
                    return Err(EditError::refused(format!(
                        "a segment inserted before segment {s} (frames {}..={}) must end within \
                         frames {}..={}; frame {last} is outside",
                        seg.first,
                        seg.last,
                        seg.first,
                        seg.last.saturating_sub(1)
                    )));
                }
                let mut v = segs.to_vec();
                v[s].first = last + 1;
                v.insert(s, Segment::new(text.clone(), seg.first, *last));
                (v, Self::Delete { index: s })
            }
            Self::Delete { index } => {
                let s = check_segment(set, *index)?;
                if segs.len() == 1 {
                    return Err(EditError::refused(
                        "the only segment cannot be deleted (a label set needs one segment)",
                    ));
                }
                let mut v = segs.to_vec();
                let gone = v.remove(s);
                let inverse = if s < v.len() {
                    v[s].first = gone.first;
                    Self::Insert {
                        index: s,
                        last: gone.last,
                        text: gone.text,
                    }
                } else {
                    v[s - 1].last = gone.last;
                    Self::Split {
                        segment: s - 1,
                        at: gone.first - 1,
                        text: gone.text,
                    }
                };
                (v, inverse)
            }
            Self::SnapBoundary { boundary, tau } => {
                let to = snap_target(set, *boundary, *tau, scores)?;
                let mut moved = Self::MoveBoundary {
                    boundary: *boundary,
                    to,
                }
                .apply(set, scores)?;
                moved.reason =
                    format!("snap boundary {boundary} to frame {to} (first p_t < {tau:.2})");
                return Ok(moved);
            }
            Self::Replace { labels } => {
                if labels.n_frames() != n {
                    return Err(EditError::refused(format!(
                        "the replacement labels cover {} frames; this episode has {n}",
                        labels.n_frames()
                    )));
                }
                let inverse = Self::Replace {
                    labels: set.clone(),
                };
                return Ok(Applied {
                    labels: labels.clone(),
                    edit: self.clone(),
                    inverse,
                    reason: self.describe(),
                });
            }
        };
        let labels = LabelSet::new(n, new).map_err(EditError::Invalid)?;
        Ok(Applied {
            labels,
            edit: self.clone(),
            inverse,
            reason: self.describe(),
        })
    }

    /// One line saying what the edit does (the reason of the store revision that saves it).
    pub fn describe(&self) -> String {
        match self {
            Self::MoveBoundary { boundary, to } => {
                format!("move boundary {boundary} to frame {to}")
            }
            Self::Split { segment, at, text } => {
                format!("split segment {segment} after frame {at} (new {text:?})")
            }
            Self::Merge { first } => format!("merge segments {first} and {}", first + 1),
            Self::Rename { segment, text } => format!("rename segment {segment} to {text:?}"),
            Self::Insert { index, last, text } => {
                format!("insert {text:?} before segment {index}, ending at frame {last}")
            }
            Self::Delete { index } => format!("delete segment {index}"),
            Self::SnapBoundary { boundary, tau } => {
                format!("snap boundary {boundary} to the first p_t < {tau:.2}")
            }
            Self::Replace { labels } => {
                format!("replace all labels ({} segments)", labels.segments().len())
            }
        }
    }
}

/// The frame a snap of `boundary` moves to: the first frame of segments `boundary` and
/// `boundary + 1` (excluding the latter's last frame, which must stay in it) with `p_t < tau`.
pub fn snap_target(
    set: &LabelSet,
    boundary: usize,
    tau: f32,
    scores: &[Option<f32>],
) -> Result<u32, EditError> {
    let b = check_boundary(set, boundary)?;
    if !(tau.is_finite() && tau > 0.0 && tau < 1.0) {
        return Err(EditError::refused(format!(
            "tau {tau} is not a threshold in (0, 1)"
        )));
    }
    let segs = set.segments();
    let (lo, hi) = (segs[b].first, segs[b + 1].last);
    (lo..hi)
        .find(|&f| matches!(scores.get(f as usize), Some(Some(p)) if *p < tau))
        .ok_or_else(|| {
            EditError::refused(format!(
                "no predicted p_t below tau {tau:.2} in frames {lo}..={} (around boundary {b})",
                hi - 1
            ))
        })
}

fn check_boundary(set: &LabelSet, b: usize) -> Result<usize, EditError> {
    let k = set.segments().len();
    if b + 1 >= k {
        return Err(EditError::refused(format!(
            "boundary {b} does not exist: {k} segment(s) have {} movable boundar{} (the last \
             segment always ends on the last frame)",
            k - 1,
            if k == 2 { "y" } else { "ies" }
        )));
    }
    Ok(b)
}

fn check_segment(set: &LabelSet, s: usize) -> Result<usize, EditError> {
    let k = set.segments().len();
    if s >= k {
        return Err(EditError::refused(format!(
            "segment {s} does not exist (the set has {k} segments, 0..={})",
            k - 1
        )));
    }
    Ok(s)
}

fn check_text(text: &str) -> Result<(), EditError> {
    if text.trim().is_empty() {
        return Err(EditError::refused("a subgoal text must not be empty"));
    }
    Ok(())
}
