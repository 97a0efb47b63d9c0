//! `sadp-annotate`: the reports of annotation and evaluation — continuation metrics (paper
//! §IV-C), the tau sweep, their PNG figures and the Markdown reports. (The label editor is
//! `sadp-labels`, which the TUI's panes use without the plotting this crate pulls in.)
//!
//! - [`evaluate`], [`tau_sweep`]: Table III metrics over held-out episodes.
//! - [`plot_tau_sweep`], [`plot_score_timeline`]: PNG figures (Fig. 3, Figs. 4–5).
//! - [`metrics_report`], [`eval_report`]: Markdown reports with Table III / Table I.

mod error;
mod font;
mod metrics;
mod plots;
mod report;

pub use error::{MetricsError, PlotError};
pub use metrics::{
    Confusion, ContinuationMetrics, EpisodeScores, NEAR_BAND, SegmentOutcome, Timing,
    check_teacher_forced, evaluate, paper_taus, segment_timing, tau_sweep,
};
pub use plots::{Band, SweepSeries, TimelinePlot, plot_score_timeline, plot_tau_sweep};
pub use report::{
    Provenance, SeedSuccess, SubgoalProgress, TaskSuccess, eval_report, mean_std, metrics_report,
    progress_table, seed_table, table1, table1_row, table3, table3_header, table3_row,
};
