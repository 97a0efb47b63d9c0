//! `sadp-annotate`: boundary edits with undo, label validation, continuation metrics (paper
//! §IV-C), the tau sweep and evaluation reports.
//!
//! - [`Edit`] / [`Editor`]: invertible edits of a [`sadp_core::LabelSet`] with undo / redo; an
//!   edit that would make an invalid set is refused and changes nothing.
//! - [`QuickMark`]: MimicGen-style marking of subgoal ends during playback.
//! - [`evaluate`], [`tau_sweep`]: Table III metrics over held-out episodes.
//! - [`plot_tau_sweep`], [`plot_score_timeline`]: PNG figures (Fig. 3, Figs. 4–5).
//! - [`metrics_report`], [`eval_report`]: Markdown reports with Table III / Table I.

mod edit;
mod editor;
mod error;
mod font;
mod mark;
mod metrics;
mod plots;
mod report;

pub use edit::{Applied, Edit, snap_target};
pub use editor::{Editor, SaveRequest};
pub use error::{EditError, MetricsError, PlotError};
pub use mark::QuickMark;
pub use metrics::{
    Confusion, ContinuationMetrics, EpisodeScores, NEAR_BAND, SegmentOutcome, Timing,
    check_teacher_forced, evaluate, paper_taus, segment_timing, tau_sweep,
};
pub use plots::{Band, SweepSeries, TimelinePlot, plot_score_timeline, plot_tau_sweep};
pub use report::{
    Provenance, SeedSuccess, SubgoalProgress, TaskSuccess, eval_report, mean_std, metrics_report,
    progress_table, seed_table, table1, table1_row, table3, table3_header, table3_row,
};
