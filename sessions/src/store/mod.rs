//! The store (DESIGN.md §4.4): one SQLite file in the data folder, in WAL mode with a busy
//! timeout so that the TUI and a training job can use it at once. Every write is one
//! `BEGIN IMMEDIATE` transaction; validation happens before it starts. Processes that register
//! episodes or change labels and the queue hold the data folder's [`WriterLock`] (one writer per
//! folder); opening the store does not take it.

mod bundles;
mod episodes;
mod error;
mod labels;
mod lock;
mod queue;
mod schema;

use std::io::Read;
use std::path::{Path, PathBuf};
use std::time::Duration;

use rusqlite::{Connection, OpenFlags};

pub use bundles::BundleRecord;
pub use episodes::{
    EpisodeId, EpisodeRecord, EpisodeStatus, Registered, Registration, ReviewEvent, ReviewState,
};
pub use error::StoreError;
pub use labels::{LabelRevision, RevisionId};
pub use lock::{Holder, LOCK_FILE, WriterLock};
pub use queue::{ExportId, ExportRecord, QueueEntry, QueueEntryId, QueueState};

/// File name of the store inside the data folder.
pub const STORE_FILE: &str = "store.sqlite";
/// Folder of episode files inside the data folder.
pub const EPISODES_DIR: &str = "episodes";

const SQLITE_MAGIC: &[u8; 16] = b"SQLite format 3\0";
const BUSY_TIMEOUT: Duration = Duration::from_secs(30);

/// A connection to the store. Open one per thread or process; SQLite serialises the writers.
#[derive(Debug)]
pub struct Store {
    conn: Connection,
    path: PathBuf,
    data_dir: PathBuf,
}

impl Store {
    /// Opens (creating if needed) the store of a data folder: `<dir>/store.sqlite`, with
    /// `<dir>/episodes/` for episode files.
    pub fn open(data_dir: &Path) -> Result<Self, StoreError> {
        let io = |action, source| StoreError::Io {
            path: data_dir.to_path_buf(),
            action,
            source,
        };
        std::fs::create_dir_all(data_dir.join(EPISODES_DIR))
            .map_err(|e| io("cannot create the data folder", e))?;
        let data_dir = data_dir
            .canonicalize()
            .map_err(|e| io("cannot resolve the data folder", e))?;
        Self::open_file(&data_dir.join(STORE_FILE))
    }

    /// Opens (creating if needed) a store file; its folder is the data folder. A file that is
    /// not SQLite, or an SQLite database of another program, is refused and left untouched.
    pub fn open_file(path: &Path) -> Result<Self, StoreError> {
        check_magic(path)?;
        let conn = Connection::open_with_flags(
            path,
            OpenFlags::SQLITE_OPEN_READ_WRITE
                | OpenFlags::SQLITE_OPEN_CREATE
                | OpenFlags::SQLITE_OPEN_NO_MUTEX,
        )
        .map_err(|source| StoreError::Sqlite {
            path: path.to_path_buf(),
            source,
        })?;
        // The file exists now: resolve it so stored episode paths are relative to its folder.
        let path = path.canonicalize().unwrap_or_else(|_| path.to_path_buf());
        let data_dir = path
            .parent()
            .map(Path::to_path_buf)
            .unwrap_or_else(|| PathBuf::from("."));
        let store = Self {
            conn,
            path,
            data_dir,
        };
        store.check_foreign()?;
        store.configure()?;
        store.migrate()?;
        Ok(store)
    }

    /// The store file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The data folder (the store file's folder).
    pub fn data_dir(&self) -> &Path {
        &self.data_dir
    }

    /// Where new episode files go: `<data>/episodes/`.
    pub fn episodes_dir(&self) -> PathBuf {
        self.data_dir.join(EPISODES_DIR)
    }

    /// The schema version of the store.
    pub fn schema_version(&self) -> Result<u32, StoreError> {
        self.conn
            .query_row("PRAGMA user_version", [], |r| r.get::<_, u32>(0))
            .map_err(|e| self.sql(e))
    }

    pub(crate) fn sql(&self, source: rusqlite::Error) -> StoreError {
        StoreError::Sqlite {
            path: self.path.clone(),
            source,
        }
    }

    pub(crate) fn conn(&self) -> &Connection {
        &self.conn
    }

    /// Runs `f` in one `BEGIN IMMEDIATE` transaction: all of it is committed, or none.
    pub(crate) fn write<T>(
        &self,
        f: impl FnOnce(&Connection) -> Result<T, StoreError>,
    ) -> Result<T, StoreError> {
        self.conn
            .execute_batch("BEGIN IMMEDIATE")
            .map_err(|e| self.sql(e))?;
        match f(&self.conn) {
            Ok(v) => match self.conn.execute_batch("COMMIT") {
                Ok(()) => Ok(v),
                Err(e) => {
                    let _ = self.conn.execute_batch("ROLLBACK");
                    Err(self.sql(e))
                }
            },
            Err(e) => {
                let _ = self.conn.execute_batch("ROLLBACK");
                Err(e)
            }
        }
    }

    fn check_foreign(&self) -> Result<(), StoreError> {
        let read = |sql: &str| {
            self.conn
                .query_row(sql, [], |r| r.get::<_, i64>(0))
                .map_err(|e| {
                    if matches!(
                        e.sqlite_error_code(),
                        Some(rusqlite::ErrorCode::NotADatabase)
                    ) {
                        StoreError::NotSqlite {
                            path: self.path.clone(),
                        }
                    } else {
                        self.sql(e)
                    }
                })
        };
        let tables = read("SELECT count(*) FROM sqlite_master")?;
        let app = read("PRAGMA application_id")?;
        let foreign = |detail: String| StoreError::Foreign {
            path: self.path.clone(),
            detail,
        };
        if app != 0 && app != schema::APPLICATION_ID {
            return Err(foreign(format!("application_id {app:#x}")));
        }
        if app == 0 && tables > 0 {
            return Err(foreign(format!(
                "{tables} schema objects but no sadp application id"
            )));
        }
        Ok(())
    }

    fn configure(&self) -> Result<(), StoreError> {
        self.conn
            .busy_timeout(BUSY_TIMEOUT)
            .map_err(|e| self.sql(e))?;
        self.conn
            .query_row("PRAGMA journal_mode = WAL", [], |r| r.get::<_, String>(0))
            .map_err(|e| self.sql(e))?;
        self.conn
            // FULL: a committed registration, label or queue change survives a power cut, not
            // only a crash (NORMAL in WAL mode may lose the last commits). Writes are rare and
            // small, so the extra fsync per commit costs nothing the operator sees.
            .execute_batch("PRAGMA synchronous = FULL; PRAGMA foreign_keys = ON;")
            .map_err(|e| self.sql(e))
    }

    fn migrate(&self) -> Result<(), StoreError> {
        let supported = schema::MIGRATIONS.len() as u32;
        self.write(|conn| {
            let version: u32 = conn
                .query_row("PRAGMA user_version", [], |r| r.get(0))
                .map_err(|e| self.sql(e))?;
            if version > supported {
                return Err(StoreError::TooNew {
                    path: self.path.clone(),
                    found: version,
                    supported,
                });
            }
            for (i, sql) in schema::MIGRATIONS.iter().enumerate().skip(version as usize) {
                conn.execute_batch(sql).map_err(|e| self.sql(e))?;
                conn.execute_batch(&format!(
                    "PRAGMA user_version = {}; PRAGMA application_id = {};",
                    i + 1,
                    schema::APPLICATION_ID
                ))
                .map_err(|e| self.sql(e))?;
            }
            Ok(())
        })
    }

    /// Path as stored: relative to the data folder when inside it.
    pub(crate) fn store_path(&self, path: &Path) -> String {
        path.strip_prefix(&self.data_dir)
            .unwrap_or(path)
            .to_string_lossy()
            .into_owned()
    }

    /// Stored path → absolute path.
    pub(crate) fn resolve_path(&self, stored: &str) -> PathBuf {
        let p = PathBuf::from(stored);
        if p.is_absolute() {
            p
        } else {
            self.data_dir.join(p)
        }
    }
}

/// Refuses an existing, non-empty file that does not start with the SQLite header.
fn check_magic(path: &Path) -> Result<(), StoreError> {
    let mut file = match std::fs::File::open(path) {
        Ok(f) => f,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
        Err(source) => {
            return Err(StoreError::Io {
                path: path.to_path_buf(),
                action: "cannot open",
                source,
            });
        }
    };
    let mut head = Vec::with_capacity(16);
    file.by_ref()
        .take(16)
        .read_to_end(&mut head)
        .map_err(|source| StoreError::Io {
            path: path.to_path_buf(),
            action: "cannot read",
            source,
        })?;
    if head.is_empty() || head.as_slice() == SQLITE_MAGIC {
        Ok(())
    } else {
        Err(StoreError::NotSqlite {
            path: path.to_path_buf(),
        })
    }
}

/// Now as RFC 3339 UTC with milliseconds (`2026-12-13T04:05:06.789Z`).
pub(crate) fn now_rfc3339() -> String {
    let d = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap_or_default();
    rfc3339(d.as_secs() as i64, d.subsec_millis())
}

/// Seconds since the epoch → RFC 3339 UTC (civil-from-days, Howard Hinnant's algorithm).
pub(crate) fn rfc3339(secs: i64, millis: u32) -> String {
    let days = secs.div_euclid(86_400);
    let rem = secs.rem_euclid(86_400);
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!(
        "{year:04}-{month:02}-{day:02}T{:02}:{:02}:{:02}.{millis:03}Z",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_store_commits_with_synchronous_full() {
        let dir = tempfile::tempdir().unwrap();
        let store = Store::open(dir.path()).unwrap();
        let level: i64 = store
            .conn()
            .query_row("PRAGMA synchronous", [], |r| r.get(0))
            .unwrap();
        assert_eq!(level, 2, "PRAGMA synchronous (2 = FULL)");
    }

    #[test]
    fn rfc3339_formats_known_instants() {
        assert_eq!(rfc3339(0, 0), "1970-01-01T00:00:00.000Z");
        assert_eq!(rfc3339(1_797_134_706, 5), "2026-12-13T04:05:06.005Z");
        assert_eq!(rfc3339(951_782_400, 0), "2000-02-29T00:00:00.000Z");
    }
}
