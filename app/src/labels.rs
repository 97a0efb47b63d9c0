//! The first label revision of a new episode: from the recorded subgoal switches (rollouts) or
//! from the operator's marks (teleop demonstrations).

use anyhow::{Context, Result, bail};

use sadp_core::{LabelSet, Plan, Segment};

/// Segments from the subgoal index recorded on every frame (runs of equal indices).
pub(crate) fn from_subgoals(plan: &Plan, subgoals: &[u32]) -> Result<LabelSet> {
    if subgoals.is_empty() {
        bail!("the episode has no frames");
    }
    let mut segments: Vec<Segment> = Vec::new();
    for (frame, &index) in subgoals.iter().enumerate() {
        let frame = frame as u32;
        match segments.last_mut() {
            Some(last) if segment_index(plan, &last.text) == Some(index as usize) => {
                last.last = frame
            }
            _ => {
                let text = plan
                    .subgoals
                    .get(index as usize)
                    .map(|s| s.text.clone())
                    .with_context(|| {
                        format!("frame {frame}: subgoal index {index} is not in the plan")
                    })?;
                segments.push(Segment::new(text, frame, frame));
            }
        }
    }
    LabelSet::new(subgoals.len() as u32, segments).context("labels from the recorded subgoals")
}

fn segment_index(plan: &Plan, text: &str) -> Option<usize> {
    plan.subgoals.iter().position(|s| s.text == text)
}

/// Segments from teleop marks: mark `i` is the last frame of subgoal `i`; the segment after the
/// last mark runs to the end of the episode. Marks on the last frame (the operator marked the
/// final subgoal too) close the final segment.
pub(crate) fn from_marks(plan: &Plan, marks: &[u32], n_frames: u32) -> Result<LabelSet> {
    if n_frames == 0 {
        bail!("the demonstration has no frames");
    }
    let ends: Vec<u32> = marks
        .iter()
        .copied()
        .filter(|&m| m + 1 < n_frames)
        .collect();
    if ends.len() >= plan.subgoals.len() {
        bail!(
            "{} subgoal ends marked before the last frame, but the plan has {} subgoals",
            ends.len(),
            plan.subgoals.len()
        );
    }
    let mut marker = sadp_labels::QuickMark::new(plan.texts()[..=ends.len()].to_vec(), n_frames)
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    for &m in &ends {
        marker
            .mark(m)
            .map_err(|e| anyhow::anyhow!("mark at frame {m}: {e}"))?;
    }
    marker.labels().map_err(|e| anyhow::anyhow!("{e}"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use sadp_core::{Primitive, Subgoal};

    fn plan() -> Plan {
        let sg = |t: &str| Subgoal {
            text: t.into(),
            primitive: Primitive::Grasp,
            target: "a".into(),
        };
        Plan::new(
            "x",
            vec!["a".into()],
            vec![sg("one"), sg("two"), sg("three")],
        )
        .unwrap()
    }

    #[test]
    fn subgoal_runs_become_segments() {
        let l = from_subgoals(&plan(), &[0, 0, 1, 1, 1, 2]).unwrap();
        assert_eq!(l.continuation(), vec![1, 0, 1, 1, 0, 0]);
        assert_eq!(l.segments()[1].text, "two");
        assert!(from_subgoals(&plan(), &[0, 5]).is_err());
    }

    #[test]
    fn marks_become_segments() {
        let l = from_marks(&plan(), &[2, 5, 9], 10).unwrap();
        assert_eq!(l.segments().len(), 3);
        assert_eq!((l.segments()[1].first, l.segments()[1].last), (3, 5));
        let partial = from_marks(&plan(), &[4], 10).unwrap();
        assert_eq!(partial.segments().len(), 2);
        assert!(from_marks(&plan(), &[1, 2, 3, 4], 10).is_err());
    }
}
