//! The one error type of the domain layer.

/// A value that violates a domain invariant. Every variant names the field at fault and the
/// offending value, so a message can be shown to the operator as it is.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum CoreError {
    /// A field holds a value outside its domain (NaN, out of range, wrong length, …).
    #[error("{field}: {reason} (got {value})")]
    InvalidField {
        field: String,
        value: String,
        reason: String,
    },
    /// A plan could not be parsed or violates the plan schema.
    #[error("plan {path}: {reason}")]
    InvalidPlan { path: String, reason: String },
    /// A label set does not cover its episode exactly once.
    #[error("labels {field}: {reason}")]
    InvalidLabels { field: String, reason: String },
}

impl CoreError {
    pub(crate) fn field(
        field: impl Into<String>,
        value: impl std::fmt::Display,
        reason: impl Into<String>,
    ) -> Self {
        // A value read from a file may hold a newline: the error stays on one line.
        let value = value.to_string();
        let value = if value.chars().any(char::is_control) {
            value.escape_debug().to_string()
        } else {
            value
        };
        Self::InvalidField {
            field: field.into(),
            value,
            reason: reason.into(),
        }
    }

    pub(crate) fn plan(path: impl Into<String>, reason: impl Into<String>) -> Self {
        Self::InvalidPlan {
            path: path.into(),
            reason: reason.into(),
        }
    }

    pub(crate) fn labels(field: impl Into<String>, reason: impl Into<String>) -> Self {
        Self::InvalidLabels {
            field: field.into(),
            reason: reason.into(),
        }
    }
}
