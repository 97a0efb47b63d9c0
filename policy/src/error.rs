//! The one error type of the policy runtime. Every message is one line naming the file, field or
//! value at fault, so the TUI can show it as it is and stay up.

use std::path::PathBuf;

/// Why a bundle or text encoder could not be loaded, or a step could not run.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PolicyError {
    /// The ONNX Runtime shared library could not be found or loaded.
    #[error("ONNX Runtime: {0}")]
    Runtime(String),
    /// A file the bundle or encoder folder needs is missing or unreadable.
    #[error("{path}: {reason}")]
    File { path: PathBuf, reason: String },
    /// A field of `policy.json` / `encoder.json` is invalid or does not match the robot or encoder.
    #[error("{file}: field `{field}`: {reason}")]
    Field {
        file: PathBuf,
        field: String,
        reason: String,
    },
    /// An ONNX graph could not be loaded (corrupted file, wrong inputs or outputs).
    #[error("{path}: not a usable ONNX graph: {reason}")]
    Graph { path: PathBuf, reason: String },
    /// Running a graph failed.
    #[error("inference in {graph}: {reason}")]
    Inference { graph: String, reason: String },
    /// A step input is invalid (empty point cloud, empty history, NaN, …).
    #[error("policy input: {0}")]
    Input(String),
    /// The network produced a non-finite value; it is never passed on.
    #[error("policy output: {0}")]
    Output(String),
}

impl PolicyError {
    pub(crate) fn field(
        file: impl Into<PathBuf>,
        field: impl Into<String>,
        reason: impl Into<String>,
    ) -> Self {
        Self::Field {
            file: file.into(),
            field: field.into(),
            reason: reason.into(),
        }
    }
}

/// Collapses a multi-line message (ONNX Runtime errors can span lines) into one line.
pub(crate) fn one_line(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}
