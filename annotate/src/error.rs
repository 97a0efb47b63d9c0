//! Errors of the reports crate: metrics and plots. Messages name what is at fault.

/// Why metrics could not be computed. Messages name the episode and frame at fault.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum MetricsError {
    /// An episode's scores do not match its labels (length, missing or non-finite values).
    #[error("episode {episode}: {reason}")]
    Scores { episode: String, reason: String },
    /// A threshold outside (0, 1) or not finite.
    #[error("tau {0} is not a threshold in (0, 1)")]
    Tau(f32),
    /// No episodes were given.
    #[error("no episodes to evaluate")]
    NoEpisodes,
}

/// Why a plot could not be written.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum PlotError {
    /// No usable TrueType font was found for the plot text.
    #[error("no font for plot text: {0}")]
    Font(String),
    /// Drawing or encoding the PNG failed.
    #[error("plot {path}: {reason}")]
    Draw { path: String, reason: String },
    /// Nothing to plot.
    #[error("plot {path}: {reason}")]
    Empty { path: String, reason: String },
}
