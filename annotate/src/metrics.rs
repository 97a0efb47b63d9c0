//! Continuation metrics exactly as the paper defines them (§IV-C).
//!
//! - Per frame, transition boundaries (`y = 0`, the last frame of each segment) are the positive
//!   class and a frame is predicted positive when `p_t < tau` (strictly below). Balanced accuracy,
//!   precision, recall and F1 are computed from the confusion counts pooled over all frames of all
//!   episodes given.
//! - Per segment, the trigger is the first frame of the segment whose score is below `tau`:
//!   *exact* if it is the segment's last frame (its boundary), *early* if it comes before, *missed*
//!   if no frame of the segment is below `tau`. Rates are shares of all segments pooled.
//! - A ratio whose denominator is zero is 0 (never NaN): precision and F1 are 0 when nothing is
//!   predicted positive; balanced accuracy averages the recall of the classes present.
//!
//! Scores are per-frame predictions along a demonstration with the labelled subgoal as the
//! active one (teacher forcing), so each segment is scored on its own; see
//! [`check_teacher_forced`] for recorded rollouts.

use sadp_core::LabelSet;

use crate::MetricsError;

/// Frames within this distance of tau count as near the threshold (paper: < 3.5 % at 0.2).
pub const NEAR_BAND: f32 = 0.05;

/// One held-out episode: its labels and one predicted `p_t` per frame.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeScores {
    /// Name shown in reports (file stem or store id).
    pub name: String,
    /// Task family name (rows of Table III).
    pub task: String,
    labels: LabelSet,
    scores: Vec<f32>,
}

impl EpisodeScores {
    /// Checks that there is one finite score in [0, 1] per labelled frame.
    pub fn new(
        name: impl Into<String>,
        task: impl Into<String>,
        labels: LabelSet,
        scores: &[Option<f32>],
    ) -> Result<Self, MetricsError> {
        let name = name.into();
        let err = |reason: String| MetricsError::Scores {
            episode: name.clone(),
            reason,
        };
        if scores.len() != labels.n_frames() as usize {
            return Err(err(format!(
                "{} scores for {} labelled frames",
                scores.len(),
                labels.n_frames()
            )));
        }
        let mut out = Vec::with_capacity(scores.len());
        for (i, s) in scores.iter().enumerate() {
            match s {
                None => {
                    return Err(err(format!(
                        "frame {i} has no predicted p_t (run the policy along the episode with \
                         `sadp-tui metrics --predict`)"
                    )));
                }
                Some(p) if !(0.0..=1.0).contains(p) => {
                    return Err(err(format!("frame {i}: p_t {p} is not within [0, 1]")));
                }
                Some(p) => out.push(*p),
            }
        }
        Ok(Self {
            name,
            task: task.into(),
            labels,
            scores: out,
        })
    }

    pub fn labels(&self) -> &LabelSet {
        &self.labels
    }

    pub fn scores(&self) -> &[f32] {
        &self.scores
    }
}

/// Per-frame confusion counts (positive = boundary frame, `y = 0`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Confusion {
    pub tp: u64,
    pub fp: u64,
    pub fn_: u64,
    pub tn: u64,
}

/// Per-segment timing counts.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Timing {
    pub exact: u64,
    pub early: u64,
    pub missed: u64,
}

/// The outcome of one segment.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SegmentOutcome {
    /// The first frame below tau is the boundary frame.
    Exact { trigger: u32 },
    /// The first frame below tau comes `lead` frames before the boundary.
    Early { trigger: u32, lead: u32 },
    /// No frame of the segment is below tau.
    Missed,
}

/// One row of Table III plus what it was computed from.
#[derive(Debug, Clone, PartialEq)]
pub struct ContinuationMetrics {
    pub tau: f32,
    pub confusion: Confusion,
    pub timing: Timing,
    pub balanced_accuracy: f64,
    pub precision: f64,
    pub recall: f64,
    pub f1: f64,
    /// Shares of segments (0..=1).
    pub exact: f64,
    pub early: f64,
    pub missed: f64,
    /// Share of frames with `|p_t - tau| <= 0.05`.
    pub near_threshold: f64,
    pub episodes: usize,
    pub frames: u64,
}

fn ratio(num: u64, den: u64) -> f64 {
    if den == 0 {
        0.0
    } else {
        num as f64 / den as f64
    }
}

fn check_tau(tau: f32) -> Result<(), MetricsError> {
    if tau.is_finite() && tau > 0.0 && tau < 1.0 {
        Ok(())
    } else {
        Err(MetricsError::Tau(tau))
    }
}

/// The outcome of every segment of `labels` under `scores` at `tau`.
pub fn segment_timing(labels: &LabelSet, scores: &[f32], tau: f32) -> Vec<SegmentOutcome> {
    labels
        .segments()
        .iter()
        .map(|s| {
            let trigger =
                (s.first..=s.last).find(|&f| scores.get(f as usize).is_some_and(|p| *p < tau));
            match trigger {
                None => SegmentOutcome::Missed,
                Some(t) if t == s.last => SegmentOutcome::Exact { trigger: t },
                Some(t) => SegmentOutcome::Early {
                    trigger: t,
                    lead: s.last - t,
                },
            }
        })
        .collect()
}

fn accumulate(ep: &EpisodeScores, tau: f32, c: &mut Confusion, t: &mut Timing, near: &mut u64) {
    let band = f64::from(NEAR_BAND) + 1e-9;
    for s in ep.labels.segments() {
        let mut triggered = false;
        for f in s.first..=s.last {
            let p = ep.scores[f as usize];
            let positive = f == s.last;
            let predicted = p < tau;
            match (positive, predicted) {
                (true, true) => c.tp += 1,
                (true, false) => c.fn_ += 1,
                (false, true) => c.fp += 1,
                (false, false) => c.tn += 1,
            }
            if (f64::from(p) - f64::from(tau)).abs() <= band {
                *near += 1;
            }
            if predicted && !triggered {
                triggered = true;
                if positive {
                    t.exact += 1;
                } else {
                    t.early += 1;
                }
            }
        }
        if !triggered {
            t.missed += 1;
        }
    }
}

/// Table III metrics over `episodes` (pooled frames and segments) at threshold `tau`.
pub fn evaluate(episodes: &[EpisodeScores], tau: f32) -> Result<ContinuationMetrics, MetricsError> {
    check_tau(tau)?;
    if episodes.is_empty() {
        return Err(MetricsError::NoEpisodes);
    }
    let (mut c, mut t, mut near) = (Confusion::default(), Timing::default(), 0u64);
    for ep in episodes {
        accumulate(ep, tau, &mut c, &mut t, &mut near);
    }
    Ok(from_counts(tau, c, t, near, episodes.len()))
}

fn from_counts(
    tau: f32,
    c: Confusion,
    t: Timing,
    near: u64,
    episodes: usize,
) -> ContinuationMetrics {
    let frames = c.tp + c.fp + c.fn_ + c.tn;
    let recall = ratio(c.tp, c.tp + c.fn_);
    let specificity = ratio(c.tn, c.tn + c.fp);
    let balanced_accuracy = match (c.tp + c.fn_ > 0, c.tn + c.fp > 0) {
        (true, true) => (recall + specificity) / 2.0,
        (true, false) => recall,
        (false, true) => specificity,
        (false, false) => 0.0,
    };
    let precision = ratio(c.tp, c.tp + c.fp);
    let f1 = if precision + recall > 0.0 {
        2.0 * precision * recall / (precision + recall)
    } else {
        0.0
    };
    let segments = t.exact + t.early + t.missed;
    ContinuationMetrics {
        tau,
        confusion: c,
        timing: t,
        balanced_accuracy,
        precision,
        recall,
        f1,
        exact: ratio(t.exact, segments),
        early: ratio(t.early, segments),
        missed: ratio(t.missed, segments),
        near_threshold: ratio(near, frames),
        episodes,
        frames,
    }
}

/// The paper's sweep: tau = 0.01, 0.02, …, 0.99.
pub fn paper_taus() -> Vec<f32> {
    (1..=99).map(|i| i as f32 / 100.0).collect()
}

/// Metrics at each tau (Fig. 3).
pub fn tau_sweep(
    episodes: &[EpisodeScores],
    taus: &[f32],
) -> Result<Vec<ContinuationMetrics>, MetricsError> {
    taus.iter().map(|&tau| evaluate(episodes, tau)).collect()
}

/// Checks that a recorded episode's scores were produced with the labelled subgoal active on
/// every frame (teacher forcing). A rollout that switched at other frames than the labels scored
/// a different subgoal there, so its recorded p_t cannot be compared with the labels: re-score it
/// along its labels instead (`--predict`).
pub fn check_teacher_forced(
    name: &str,
    labels: &LabelSet,
    active_subgoal: &[u32],
) -> Result<(), MetricsError> {
    for (i, s) in labels.segments().iter().enumerate() {
        for f in s.first..=s.last {
            let active = active_subgoal.get(f as usize).copied();
            if active != Some(i as u32) {
                return Err(MetricsError::Scores {
                    episode: name.to_owned(),
                    reason: format!(
                        "frame {f}: recorded p_t is for subgoal {} but the labels say subgoal {i} \
                         (the rollout switched elsewhere); re-score along the labels with --predict",
                        active.map_or("<none>".to_owned(), |a| a.to_string())
                    ),
                });
            }
        }
    }
    Ok(())
}
