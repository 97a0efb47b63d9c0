//! Episodes in the store: registration from the file (hash, metadata, frame count, interrupted
//! or not) and the review state.

use std::fmt;
use std::path::{Path, PathBuf};

use rusqlite::{OptionalExtension, Row, params};
use sadp_core::EpisodeMeta;

use super::{Store, StoreError, now_rfc3339};
use crate::hash::sha256_file;
use crate::{EpisodeError, EpisodeReader};

/// Row id of an episode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct EpisodeId(pub i64);

impl fmt::Display for EpisodeId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.0)
    }
}

/// Whether the recording was closed properly.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum EpisodeStatus {
    /// Finished by the recorder (summary and final metadata present).
    Recorded,
    /// The recorder stopped early (killed or dropped); frames are those recovered.
    Interrupted,
}

impl EpisodeStatus {
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Recorded => "recorded",
            Self::Interrupted => "interrupted",
        }
    }

    fn parse(s: &str) -> Option<Self> {
        match s {
            "recorded" => Some(Self::Recorded),
            "interrupted" => Some(Self::Interrupted),
            _ => None,
        }
    }
}

/// The operator's verdict on an episode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ReviewState {
    Unreviewed,
    Accepted,
    Rejected,
}

impl ReviewState {
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Unreviewed => "unreviewed",
            Self::Accepted => "accepted",
            Self::Rejected => "rejected",
        }
    }

    fn parse(s: &str) -> Option<Self> {
        match s {
            "unreviewed" => Some(Self::Unreviewed),
            "accepted" => Some(Self::Accepted),
            "rejected" => Some(Self::Rejected),
            _ => None,
        }
    }
}

impl fmt::Display for ReviewState {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// One registered episode.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeRecord {
    pub id: EpisodeId,
    /// Absolute path of the episode file.
    pub path: PathBuf,
    /// SHA-256 (hex) of the file when registered.
    pub sha256: String,
    pub meta: EpisodeMeta,
    /// Frames in the file (recovered frames for an interrupted one).
    pub n_frames: u32,
    pub status: EpisodeStatus,
    pub review: ReviewState,
    pub registered_at: String,
}

/// What registering one file found by [`Store::register_unlisted`] gave.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum Registered {
    /// A readable episode (recorded or interrupted).
    Episode(Box<EpisodeRecord>),
    /// A file cut off before its first record (0 bytes or only its header): listed as empty
    /// once ([`Store::empty_episode_files`]), never again tried or reported.
    Empty { bytes: u64 },
}

/// The outcome of registering one file found by [`Store::register_unlisted`].
pub type Registration = (PathBuf, Result<Registered, StoreError>);

/// One change of review state.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ReviewEvent {
    pub state: ReviewState,
    pub author: String,
    pub note: String,
    pub at: String,
}

const EPISODE_COLUMNS: &str =
    "id, path, sha256, meta_json, n_frames, status, review, registered_at";

impl Store {
    /// Registers an episode file: reads its summary (or recovers it when it has none), hashes
    /// it and records it as `recorded` or `interrupted` with its frame count. Registering the
    /// same unchanged file again returns the existing record. A file that cannot be read is
    /// refused and nothing is written.
    pub fn register_episode(&self, path: &Path) -> Result<EpisodeRecord, StoreError> {
        let path = path.canonicalize().map_err(|source| StoreError::Io {
            path: path.to_path_buf(),
            action: "cannot find the episode file",
            source,
        })?;
        let reader = EpisodeReader::open_or_recover(&path)?;
        let status = if reader.is_interrupted() {
            EpisodeStatus::Interrupted
        } else {
            EpisodeStatus::Recorded
        };
        let n_frames = u32::try_from(reader.n_frames()).map_err(|_| StoreError::Invalid {
            field: "n_frames",
            reason: format!("{} frames do not fit the store", reader.n_frames()),
        })?;
        let sha256 = sha256_file(&path).map_err(|source| StoreError::Io {
            path: path.clone(),
            action: "cannot hash the episode file",
            source,
        })?;
        let meta_json = serde_json::to_string(reader.meta()).map_err(|e| StoreError::Invalid {
            field: "meta",
            reason: e.to_string(),
        })?;
        let stored = self.store_path(&path);
        let id = self.write(|conn| {
            let existing: Option<(i64, String)> = conn
                .query_row(
                    "SELECT id, sha256 FROM episodes WHERE path = ?1",
                    [&stored],
                    |r| Ok((r.get(0)?, r.get(1)?)),
                )
                .optional()
                .map_err(|e| self.sql(e))?;
            if let Some((id, hash)) = existing {
                if hash == sha256 {
                    return Ok(id);
                }
                return Err(StoreError::Conflict(format!(
                    "{} is registered as episode {id} with sha256 {hash}, but the file now hashes to {sha256} (episode files are immutable)",
                    path.display()
                )));
            }
            conn.execute(
                "INSERT INTO episodes (path, sha256, meta_json, instruction, n_frames, status, registered_at)
                 VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7)",
                params![
                    stored,
                    sha256,
                    meta_json,
                    reader.meta().instruction,
                    n_frames,
                    status.as_str(),
                    now_rfc3339()
                ],
            )
            .map_err(|e| self.sql(e))?;
            Ok(conn.last_insert_rowid())
        })?;
        self.episode(EpisodeId(id))
    }

    /// Registers every `*.mcap` in the episodes folder that the store does not list yet (e.g.
    /// recordings whose process was killed). Returns each file with its outcome; an empty file
    /// (see [`Registered::Empty`]) is listed as such and left out of later calls.
    pub fn register_unlisted(&self) -> Result<Vec<Registration>, StoreError> {
        let dir = self.episodes_dir();
        let entries = std::fs::read_dir(&dir).map_err(|source| StoreError::Io {
            path: dir.clone(),
            action: "cannot list",
            source,
        })?;
        let mut files: Vec<PathBuf> = entries
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|x| x == "mcap"))
            .collect();
        files.sort();
        let mut out = Vec::new();
        let empty: std::collections::HashSet<PathBuf> = self
            .empty_episode_files()?
            .into_iter()
            .map(|(p, _)| p)
            .collect();
        for file in files {
            let known = empty.contains(&file.canonicalize().unwrap_or_else(|_| file.clone()));
            if !known && self.episode_by_path(&file)?.is_none() {
                let result = match self.register_episode(&file) {
                    Ok(rec) => Ok(Registered::Episode(Box::new(rec))),
                    Err(StoreError::Episode(EpisodeError::Empty { len, .. })) => self
                        .register_empty(&file, len)
                        .map(|()| Registered::Empty { bytes: len }),
                    Err(e) => Err(e),
                };
                out.push((file, result));
            }
        }
        Ok(out)
    }

    /// Episode files listed as empty (cut off before their first record), with their size.
    pub fn empty_episode_files(&self) -> Result<Vec<(PathBuf, u64)>, StoreError> {
        let mut stmt = self
            .conn()
            .prepare("SELECT path, bytes FROM empty_episode_files ORDER BY path")
            .map_err(|e| self.sql(e))?;
        let rows = stmt
            .query_map([], |r| Ok((r.get::<_, String>(0)?, r.get::<_, i64>(1)?)))
            .map_err(|e| self.sql(e))?;
        let mut out = Vec::new();
        for row in rows {
            let (path, bytes) = row.map_err(|e| self.sql(e))?;
            out.push((self.resolve_path(&path), bytes.max(0) as u64));
        }
        Ok(out)
    }

    fn register_empty(&self, file: &Path, bytes: u64) -> Result<(), StoreError> {
        let path = file.canonicalize().map_err(|source| StoreError::Io {
            path: file.to_path_buf(),
            action: "cannot find the episode file",
            source,
        })?;
        let stored = self.store_path(&path);
        self.write(|conn| {
            conn.execute(
                "INSERT OR IGNORE INTO empty_episode_files (path, bytes, registered_at)
                 VALUES (?1, ?2, ?3)",
                params![stored, bytes as i64, now_rfc3339()],
            )
            .map_err(|e| self.sql(e))?;
            Ok(())
        })
    }

    /// One episode.
    pub fn episode(&self, id: EpisodeId) -> Result<EpisodeRecord, StoreError> {
        self.conn()
            .query_row(
                &format!("SELECT {EPISODE_COLUMNS} FROM episodes WHERE id = ?1"),
                [id.0],
                |r| Ok(self.episode_row(r)),
            )
            .optional()
            .map_err(|e| self.sql(e))?
            .ok_or_else(|| StoreError::not_found("episode", id))?
    }

    /// The episode registered for a file, if any.
    pub fn episode_by_path(&self, path: &Path) -> Result<Option<EpisodeRecord>, StoreError> {
        let path = path.canonicalize().unwrap_or_else(|_| path.to_path_buf());
        let stored = self.store_path(&path);
        self.conn()
            .query_row(
                &format!("SELECT {EPISODE_COLUMNS} FROM episodes WHERE path = ?1"),
                [stored],
                |r| Ok(self.episode_row(r)),
            )
            .optional()
            .map_err(|e| self.sql(e))?
            .transpose()
    }

    /// Every episode, oldest first.
    pub fn episodes(&self) -> Result<Vec<EpisodeRecord>, StoreError> {
        let mut stmt = self
            .conn()
            .prepare(&format!(
                "SELECT {EPISODE_COLUMNS} FROM episodes ORDER BY id"
            ))
            .map_err(|e| self.sql(e))?;
        let rows = stmt
            .query_map([], |r| Ok(self.episode_row(r)))
            .map_err(|e| self.sql(e))?;
        let mut out = Vec::new();
        for row in rows {
            out.push(row.map_err(|e| self.sql(e))??);
        }
        Ok(out)
    }

    /// Sets the review state of an episode and records who did it and why.
    pub fn set_review(
        &self,
        id: EpisodeId,
        state: ReviewState,
        author: &str,
        note: &str,
    ) -> Result<(), StoreError> {
        require_author(author)?;
        self.write(|conn| {
            let n = conn
                .execute(
                    "UPDATE episodes SET review = ?1 WHERE id = ?2",
                    params![state.as_str(), id.0],
                )
                .map_err(|e| self.sql(e))?;
            if n == 0 {
                return Err(StoreError::not_found("episode", id));
            }
            conn.execute(
                "INSERT INTO review_history (episode_id, state, author, note, at) VALUES (?1, ?2, ?3, ?4, ?5)",
                params![id.0, state.as_str(), author, note, now_rfc3339()],
            )
            .map_err(|e| self.sql(e))?;
            Ok(())
        })
    }

    /// The operator's verdict on an episode's success (`None`: unknown), over what the file
    /// recorded (the simulator's judge, or the teleop save): the store's copy of the metadata
    /// changes, the file does not, and the change is a review-history row naming both values.
    pub fn set_success(
        &self,
        id: EpisodeId,
        success: Option<bool>,
        author: &str,
    ) -> Result<(), StoreError> {
        require_author(author)?;
        let word = |s: Option<bool>| match s {
            Some(true) => "success",
            Some(false) => "failure",
            None => "unknown",
        };
        self.write(|conn| {
            let (meta_json, review): (String, String) = conn
                .query_row(
                    "SELECT meta_json, review FROM episodes WHERE id = ?1",
                    [id.0],
                    |r| Ok((r.get(0)?, r.get(1)?)),
                )
                .optional()
                .map_err(|e| self.sql(e))?
                .ok_or_else(|| StoreError::not_found("episode", id))?;
            let mut meta: EpisodeMeta =
                serde_json::from_str(&meta_json).map_err(|e| StoreError::BadRow {
                    table: "episodes",
                    id: id.0,
                    detail: format!("meta_json: {e}"),
                })?;
            let before = meta.success;
            meta.success = success;
            let meta_json = serde_json::to_string(&meta).map_err(|e| StoreError::Invalid {
                field: "meta_json",
                reason: e.to_string(),
            })?;
            conn.execute(
                "UPDATE episodes SET meta_json = ?1 WHERE id = ?2",
                params![meta_json, id.0],
            )
            .map_err(|e| self.sql(e))?;
            let note = format!(
                "success set to {} (recorded: {})",
                word(success),
                word(before)
            );
            conn.execute(
                "INSERT INTO review_history (episode_id, state, author, note, at) VALUES (?1, ?2, ?3, ?4, ?5)",
                params![id.0, review, author, note, now_rfc3339()],
            )
            .map_err(|e| self.sql(e))?;
            Ok(())
        })
    }

    /// Every review change of an episode, oldest first.
    pub fn review_history(&self, id: EpisodeId) -> Result<Vec<ReviewEvent>, StoreError> {
        let mut stmt = self
            .conn()
            .prepare("SELECT id, state, author, note, at FROM review_history WHERE episode_id = ?1 ORDER BY id")
            .map_err(|e| self.sql(e))?;
        let rows = stmt
            .query_map([id.0], |r| {
                Ok((
                    r.get::<_, i64>(0)?,
                    r.get::<_, String>(1)?,
                    r.get(2)?,
                    r.get(3)?,
                    r.get(4)?,
                ))
            })
            .map_err(|e| self.sql(e))?;
        let mut out = Vec::new();
        for row in rows {
            let (row_id, state, author, note, at) = row.map_err(|e| self.sql(e))?;
            let state = ReviewState::parse(&state).ok_or_else(|| StoreError::BadRow {
                table: "review_history",
                id: row_id,
                detail: format!("unknown state `{state}`"),
            })?;
            out.push(ReviewEvent {
                state,
                author,
                note,
                at,
            });
        }
        Ok(out)
    }

    fn episode_row(&self, r: &Row<'_>) -> Result<EpisodeRecord, StoreError> {
        let sql = |e| self.sql(e);
        let id: i64 = r.get(0).map_err(sql)?;
        let path: String = r.get(1).map_err(sql)?;
        let sha256: String = r.get(2).map_err(sql)?;
        let meta_json: String = r.get(3).map_err(sql)?;
        let n_frames: u32 = r.get(4).map_err(sql)?;
        let status: String = r.get(5).map_err(sql)?;
        let review: String = r.get(6).map_err(sql)?;
        let registered_at: String = r.get(7).map_err(sql)?;
        let bad = |detail: String| StoreError::BadRow {
            table: "episodes",
            id,
            detail,
        };
        let meta: EpisodeMeta =
            serde_json::from_str(&meta_json).map_err(|e| bad(format!("meta_json: {e}")))?;
        Ok(EpisodeRecord {
            id: EpisodeId(id),
            path: self.resolve_path(&path),
            sha256,
            meta,
            n_frames,
            status: EpisodeStatus::parse(&status)
                .ok_or_else(|| bad(format!("unknown status `{status}`")))?,
            review: ReviewState::parse(&review)
                .ok_or_else(|| bad(format!("unknown review state `{review}`")))?,
            registered_at,
        })
    }
}

pub(crate) fn require_author(author: &str) -> Result<(), StoreError> {
    if author.trim().is_empty() {
        return Err(StoreError::Invalid {
            field: "author",
            reason: "must not be empty".into(),
        });
    }
    Ok(())
}
