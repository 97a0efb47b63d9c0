//! Subgoal label sets (DESIGN.md §4.4): a list of segments covering an episode exactly once, and
//! the per-frame continuation labels derived from them (0 on the last frame of each segment).

use serde::{Deserialize, Serialize};

use crate::CoreError;

/// One subgoal segment: frames `first..=last` carry subgoal `text`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Segment {
    pub text: String,
    pub first: u32,
    pub last: u32,
}

impl Segment {
    pub fn new(text: impl Into<String>, first: u32, last: u32) -> Self {
        Self {
            text: text.into(),
            first,
            last,
        }
    }

    pub fn len(&self) -> u32 {
        self.last.saturating_sub(self.first) + 1
    }

    pub fn is_empty(&self) -> bool {
        self.last < self.first
    }
}

/// Segments that cover frames `0..n_frames` without gaps or overlaps, each non-empty with a
/// non-empty text. Only constructible through [`LabelSet::new`], so a value is always valid.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct LabelSet {
    n_frames: u32,
    segments: Vec<Segment>,
}

impl LabelSet {
    /// Validates and builds a label set for an episode of `n_frames` frames.
    pub fn new(n_frames: u32, segments: Vec<Segment>) -> Result<Self, CoreError> {
        if n_frames == 0 {
            return Err(CoreError::labels(
                "n_frames",
                "an episode must have at least one frame",
            ));
        }
        if segments.is_empty() {
            return Err(CoreError::labels(
                "segments",
                "must contain at least one segment",
            ));
        }
        let mut expected_first = 0u32;
        for (i, s) in segments.iter().enumerate() {
            if s.text.trim().is_empty() {
                return Err(CoreError::labels(
                    format!("segments[{i}].text"),
                    "must not be empty",
                ));
            }
            if s.is_empty() {
                return Err(CoreError::labels(
                    format!("segments[{i}]"),
                    format!("is empty (first {} > last {})", s.first, s.last),
                ));
            }
            if s.first < expected_first {
                return Err(CoreError::labels(
                    format!("segments[{i}].first"),
                    format!(
                        "{} overlaps the previous segment, which ends at frame {}",
                        s.first,
                        expected_first - 1
                    ),
                ));
            }
            if s.first > expected_first {
                return Err(CoreError::labels(
                    format!("segments[{i}].first"),
                    format!(
                        "{} leaves frames {expected_first}..={} unlabelled",
                        s.first,
                        s.first - 1
                    ),
                ));
            }
            expected_first = s.last.saturating_add(1);
        }
        if expected_first != n_frames {
            let last = segments.len() - 1;
            return Err(CoreError::labels(
                format!("segments[{last}].last"),
                format!(
                    "{} does not end the episode (last frame is {})",
                    expected_first - 1,
                    n_frames - 1
                ),
            ));
        }
        Ok(Self { n_frames, segments })
    }

    /// Rebuilds segments from continuation labels: each 0 closes a segment. The number of zeros
    /// must equal the number of texts, and the last frame must be a 0.
    pub fn from_continuation(labels: &[u8], texts: &[String]) -> Result<Self, CoreError> {
        if let Some(i) = labels.iter().position(|&y| y > 1) {
            return Err(CoreError::labels(
                format!("continuation[{i}]"),
                format!("{} is not a label (expected 0 or 1)", labels[i]),
            ));
        }
        let ends: Vec<u32> = labels
            .iter()
            .enumerate()
            .filter(|(_, y)| **y == 0)
            .map(|(i, _)| i as u32)
            .collect();
        if labels.last() != Some(&0) {
            return Err(CoreError::labels(
                "continuation",
                "the last frame must be 0 (the end of the last subgoal)",
            ));
        }
        if ends.len() != texts.len() {
            return Err(CoreError::labels(
                "continuation",
                format!(
                    "{} boundaries (zeros) for {} subgoal texts",
                    ends.len(),
                    texts.len()
                ),
            ));
        }
        let mut first = 0;
        let segments = ends
            .iter()
            .zip(texts)
            .map(|(&last, text)| {
                let s = Segment::new(text.clone(), first, last);
                first = last + 1;
                s
            })
            .collect();
        Self::new(labels.len() as u32, segments)
    }

    pub fn n_frames(&self) -> u32 {
        self.n_frames
    }

    pub fn segments(&self) -> &[Segment] {
        &self.segments
    }

    pub fn into_segments(self) -> Vec<Segment> {
        self.segments
    }

    /// Continuation label per frame: 0 on the last frame of each segment, 1 elsewhere.
    pub fn continuation(&self) -> Vec<u8> {
        let mut labels = vec![1u8; self.n_frames as usize];
        for s in &self.segments {
            labels[s.last as usize] = 0;
        }
        labels
    }

    /// Index of the segment that contains `frame`.
    pub fn segment_of(&self, frame: u32) -> Option<usize> {
        self.segments
            .iter()
            .position(|s| s.first <= frame && frame <= s.last)
    }
}

impl<'de> Deserialize<'de> for LabelSet {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        #[derive(Deserialize)]
        struct Raw {
            n_frames: u32,
            segments: Vec<Segment>,
        }
        let raw = Raw::deserialize(d)?;
        Self::new(raw.n_frames, raw.segments).map_err(serde::de::Error::custom)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn texts(n: usize) -> Vec<String> {
        (0..n).map(|i| format!("subgoal {i}")).collect()
    }

    #[test]
    fn continuation_is_zero_on_segment_ends() {
        let set = LabelSet::new(
            6,
            vec![
                Segment::new("a", 0, 2),
                Segment::new("b", 3, 3),
                Segment::new("c", 4, 5),
            ],
        )
        .unwrap();
        assert_eq!(set.continuation(), vec![1, 1, 0, 0, 1, 0]);
        assert_eq!(set.segment_of(3), Some(1));
    }

    #[test]
    fn invalid_sets_name_the_problem() {
        let overlap = LabelSet::new(6, vec![Segment::new("a", 0, 3), Segment::new("b", 3, 5)]);
        assert!(
            overlap
                .unwrap_err()
                .to_string()
                .contains("segments[1].first: 3 overlaps")
        );
        let gap = LabelSet::new(6, vec![Segment::new("a", 0, 1), Segment::new("b", 3, 5)]);
        assert!(gap.unwrap_err().to_string().contains("leaves frames 2..=2"));
        let short = LabelSet::new(6, vec![Segment::new("a", 0, 4)]);
        assert!(
            short
                .unwrap_err()
                .to_string()
                .contains("does not end the episode")
        );
        let empty = LabelSet::new(6, vec![Segment::new("a", 0, 2), Segment::new("b", 4, 3)]);
        assert!(empty.unwrap_err().to_string().contains("is empty"));
        let no_text = LabelSet::new(3, vec![Segment::new(" ", 0, 2)]);
        assert!(
            no_text
                .unwrap_err()
                .to_string()
                .contains("text: must not be empty")
        );
    }

    #[test]
    fn from_continuation_checks_counts() {
        let err = LabelSet::from_continuation(&[1, 1, 1], &texts(1)).unwrap_err();
        assert!(err.to_string().contains("last frame must be 0"), "{err}");
        let err = LabelSet::from_continuation(&[1, 0, 1, 0], &texts(3)).unwrap_err();
        assert!(err.to_string().contains("2 boundaries"), "{err}");
    }

    proptest! {
        #[test]
        fn segments_and_continuation_round_trip(lens in proptest::collection::vec(1u32..15, 1..8)) {
            let mut first = 0;
            let segs: Vec<_> = lens.iter().enumerate().map(|(i, l)| {
                let s = Segment::new(format!("s{i}"), first, first + l - 1);
                first += l;
                s
            }).collect();
            let set = LabelSet::new(first, segs).unwrap();
            let back = LabelSet::from_continuation(&set.continuation(), &texts(lens.len())
                .iter().enumerate().map(|(i, _)| format!("s{i}")).collect::<Vec<_>>()).unwrap();
            prop_assert_eq!(back, set);
        }
    }
}
