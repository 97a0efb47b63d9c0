//! Why an edit was refused. Messages say what was refused and why, so the TUI can show them to the
//! operator as they are.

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
