//! `sadp-annotate`: boundary edits with undo, label validation, continuation metrics (paper
//! §IV-C), the tau sweep and evaluation reports.
//!
//! - [`Edit`] / [`Editor`]: invertible edits of a [`sadp_core::LabelSet`] with undo / redo; an
//!   edit that would make an invalid set is refused and changes nothing.
//! - [`QuickMark`]: MimicGen-style marking of subgoal ends during playback.
//! - [`evaluate`], [`tau_sweep`]: Table III metrics over held-out episodes.

mod edit;
mod editor;
mod error;
mod mark;
mod metrics;

pub use edit::{Applied, Edit, snap_target};
pub use editor::{Editor, SaveRequest};
pub use error::{EditError, MetricsError};
pub use mark::QuickMark;
pub use metrics::{
    Confusion, ContinuationMetrics, EpisodeScores, NEAR_BAND, SegmentOutcome, Timing,
    check_teacher_forced, evaluate, paper_taus, segment_timing, tau_sweep,
};
