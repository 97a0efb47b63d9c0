//! Errors of the annotation crate. Messages say what was refused and why, so the TUI can show
//! them to the operator as they are.

use sadp_core::CoreError;

/// Why an edit was refused. A refused edit changes nothing.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum EditError {
    /// The edit does not fit the current set (index or frame out of range, empty text, …).
    #[error("edit refused: {0}")]
    Refused(String),
    /// The edit would produce a set that is not a valid label set.
    #[error("edit refused: {0}")]
    Invalid(CoreError),
    /// Undo or redo with nothing to undo or redo.
    #[error("nothing to {0}")]
    NothingTo(&'static str),
}

impl EditError {
    pub(crate) fn refused(reason: impl Into<String>) -> Self {
        Self::Refused(reason.into())
    }
}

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
