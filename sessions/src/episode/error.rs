//! Errors of episode files: every message names the file and the problem in one line.

use std::path::PathBuf;

use sadp_core::CoreError;

/// Why an episode file could not be written or read.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum EpisodeError {
    /// The operating system refused a read or write.
    #[error("episode file {}: {action}: {source}", path.display())]
    Io {
        path: PathBuf,
        action: &'static str,
        source: std::io::Error,
    },
    /// The file does not start with the MCAP magic bytes.
    #[error("episode file {}: not an MCAP file (the first 8 bytes are not the MCAP magic)", path.display())]
    NotMcap { path: PathBuf },
    /// The recorder was stopped before its first record reached the disk (0 bytes, part of the
    /// magic, or only the header): there is nothing to read, and nothing was lost but the start.
    #[error(
        "episode file {}: empty ({len} bytes: the recorder stopped before writing its first record)",
        path.display()
    )]
    Empty { path: PathBuf, len: u64 },
    /// The file has no summary section: the recorder was stopped before `finish`.
    #[error(
        "episode file {}: no summary section (recording interrupted or file truncated at byte {len}); EpisodeReader::recover reads its complete chunks",
        path.display()
    )]
    NoSummary { path: PathBuf, len: u64 },
    /// The file's structure is damaged.
    #[error("episode file {}: corrupt: {detail}", path.display())]
    Corrupt { path: PathBuf, detail: String },
    /// The `sadp.episode` metadata record is missing or malformed.
    #[error("episode file {}: metadata {}: {detail}", path.display(), super::METADATA_NAME)]
    Metadata { path: PathBuf, detail: String },
    /// A step or event handed to the writer violates an invariant.
    #[error("episode file {}: refusing to record step {step}: {source}", path.display())]
    InvalidStep {
        path: PathBuf,
        step: u32,
        source: CoreError,
    },
    /// Steps must be written in order 0, 1, 2, … without gaps.
    #[error("episode file {}: step {got} written out of order (expected step {expected})", path.display())]
    StepOutOfOrder {
        path: PathBuf,
        expected: u32,
        got: u32,
    },
    /// The MCAP library failed while writing.
    #[error("episode file {}: MCAP write failed: {}", path.display(), with_causes(source))]
    Write {
        path: PathBuf,
        source: mcap::McapError,
    },
    /// The file already exists (episode files are immutable once written).
    #[error("episode file {}: already exists (episode files are never overwritten)", path.display())]
    Exists { path: PathBuf },
}

/// An error and its causes on one line (the MCAP library's I/O error hides the OS's reason,
/// e.g. "No space left on device", in its source).
fn with_causes(e: &dyn std::error::Error) -> String {
    let mut text = e.to_string();
    let mut cause = e.source();
    while let Some(c) = cause {
        text.push_str(": ");
        text.push_str(&c.to_string());
        cause = c.source();
    }
    text
}

impl EpisodeError {
    pub(crate) fn io(path: &std::path::Path, action: &'static str, source: std::io::Error) -> Self {
        Self::Io {
            path: path.to_path_buf(),
            action,
            source,
        }
    }

    pub(crate) fn corrupt(path: &std::path::Path, detail: impl Into<String>) -> Self {
        Self::Corrupt {
            path: path.to_path_buf(),
            detail: detail.into(),
        }
    }

    pub(crate) fn write(path: &std::path::Path, source: mcap::McapError) -> Self {
        Self::Write {
            path: path.to_path_buf(),
            source,
        }
    }
}
