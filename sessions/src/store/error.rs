//! Errors of the store: each names the store file or the row at fault.

use std::path::PathBuf;

use sadp_core::CoreError;

use crate::EpisodeError;

/// Why a store operation failed. Every failure leaves the store as it was.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum StoreError {
    /// The file exists but is not an SQLite database; it was not modified.
    #[error("store {}: not an SQLite database (file left untouched)", path.display())]
    NotSqlite { path: PathBuf },
    /// An SQLite database of some other program.
    #[error("store {}: not a sadp store: {detail} (file left untouched)", path.display())]
    Foreign { path: PathBuf, detail: String },
    /// Written by a newer sadp with a schema this one does not know.
    #[error("store {}: schema version {found} is newer than this program supports ({supported})", path.display())]
    TooNew {
        path: PathBuf,
        found: u32,
        supported: u32,
    },
    /// Another process holds the data folder's writer lock (`WriterLock`); nothing was done.
    #[error(
        "data folder {} is in use by another sadp-tui ({holder}){}; let it finish or quit it, \
         then try again (metrics, eval and train may run beside it)",
        dir.display(),
        holder.doing()
    )]
    InUse {
        dir: PathBuf,
        holder: super::lock::Holder,
    },
    /// SQLite failed.
    #[error("store {}: {source}", path.display())]
    Sqlite {
        path: PathBuf,
        source: rusqlite::Error,
    },
    /// The file system failed.
    #[error("store {}: {action}: {source}", path.display())]
    Io {
        path: PathBuf,
        action: &'static str,
        source: std::io::Error,
    },
    /// An episode file could not be read; nothing was registered.
    #[error("{0}")]
    Episode(#[from] EpisodeError),
    /// No row with that id.
    #[error("store: no {what} {id}")]
    NotFound { what: &'static str, id: String },
    /// A label revision that does not fit its episode; nothing was written.
    #[error("store: episode {episode}: label revision refused: {source}")]
    Labels { episode: i64, source: CoreError },
    /// A registration that contradicts an existing row.
    #[error("store: {0}")]
    Conflict(String),
    /// An episode that cannot be queued (not accepted, no labels, already queued).
    #[error("store: episode {episode} cannot be queued: {reason}")]
    NotQueueable { episode: i64, reason: String },
    /// A retraining-queue transition the state machine does not allow.
    #[error("store: queue entry {entry}: illegal transition {from} → {to}{hint}")]
    IllegalTransition {
        entry: i64,
        from: String,
        to: String,
        hint: String,
    },
    /// A training run over a queue entry that is not ready for it (only `exported` entries
    /// start training; `training` ones only when the run resumes).
    #[error("store: queue entry {entry} is {state}; only exported entries can be trained{hint}")]
    NotTrainable {
        entry: i64,
        state: String,
        hint: String,
    },
    /// A stored value that does not parse (the store was edited by hand or damaged).
    #[error("store: {table} row {id}: {detail}")]
    BadRow {
        table: &'static str,
        id: i64,
        detail: String,
    },
    /// An argument that cannot be stored (empty author, …).
    #[error("store: {field}: {reason}")]
    Invalid { field: &'static str, reason: String },
}

impl StoreError {
    pub(crate) fn not_found(what: &'static str, id: impl std::fmt::Display) -> Self {
        Self::NotFound {
            what,
            id: id.to_string(),
        }
    }
}
