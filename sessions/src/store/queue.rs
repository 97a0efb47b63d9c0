//! The retraining queue: queued → exported → training → trained → deployed, or failed (with a
//! reason) from any state before deployed. Any other move is an error and changes nothing.

use std::fmt;

use rusqlite::{Connection, OptionalExtension, Row, params};

use super::{EpisodeId, ReviewState, Store, StoreError, now_rfc3339};

/// Row id of a queue entry.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct QueueEntryId(pub i64);

impl fmt::Display for QueueEntryId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.0)
    }
}

/// Row id of a training-set export.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct ExportId(pub i64);

impl fmt::Display for ExportId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.0)
    }
}

/// State of a queue entry.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum QueueState {
    Queued,
    Exported,
    Training,
    Trained,
    Deployed,
    Failed,
}

impl QueueState {
    pub const ALL: [QueueState; 6] = [
        Self::Queued,
        Self::Exported,
        Self::Training,
        Self::Trained,
        Self::Deployed,
        Self::Failed,
    ];

    pub fn as_str(self) -> &'static str {
        match self {
            Self::Queued => "queued",
            Self::Exported => "exported",
            Self::Training => "training",
            Self::Trained => "trained",
            Self::Deployed => "deployed",
            Self::Failed => "failed",
        }
    }

    pub fn parse(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|q| q.as_str() == s)
    }

    /// The next state on the happy path, if any.
    pub fn next(self) -> Option<Self> {
        match self {
            Self::Queued => Some(Self::Exported),
            Self::Exported => Some(Self::Training),
            Self::Training => Some(Self::Trained),
            Self::Trained => Some(Self::Deployed),
            Self::Deployed | Self::Failed => None,
        }
    }

    /// Whether the entry is still on its way (not deployed, not failed).
    pub fn is_active(self) -> bool {
        !matches!(self, Self::Deployed | Self::Failed)
    }

    /// Whether the state machine allows `self → to`.
    pub fn can_move_to(self, to: Self) -> bool {
        self.next() == Some(to) || (to == Self::Failed && self.is_active())
    }
}

impl fmt::Display for QueueState {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// One entry of the retraining queue.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct QueueEntry {
    pub id: QueueEntryId,
    pub episode: EpisodeId,
    pub state: QueueState,
    /// Why it failed (for `failed`).
    pub reason: Option<String>,
    /// The export that took it (from `exported` on).
    pub export: Option<ExportId>,
    /// The bundle trained on it (from `trained` on, when given).
    pub bundle: Option<String>,
    pub created_at: String,
    pub updated_at: String,
}

/// One training-set export.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ExportRecord {
    pub id: ExportId,
    pub dir: String,
    pub dataset_sha256: String,
    pub encoder_id: String,
    pub n_episodes: u32,
    pub n_frames: u64,
    pub created_at: String,
}

const COLUMNS: &str = "id, episode_id, state, reason, export_id, bundle_id, created_at, updated_at";

impl Store {
    /// Queues an accepted, labelled episode for retraining. Refused for an episode that is
    /// unreviewed or rejected, has no label revision, or already has an active entry.
    pub fn queue_episode(&self, episode: EpisodeId) -> Result<QueueEntry, StoreError> {
        let record = self.episode(episode)?;
        let refuse = |reason: String| StoreError::NotQueueable {
            episode: episode.0,
            reason,
        };
        if record.review != ReviewState::Accepted {
            return Err(refuse(format!(
                "it is {} (only accepted episodes are queued)",
                record.review
            )));
        }
        if self.latest_labels(episode)?.is_none() {
            return Err(refuse("it has no label revision".into()));
        }
        let id = self.write(|conn| {
            let active: Option<(i64, String)> = conn
                .query_row(
                    "SELECT id, state FROM queue WHERE episode_id = ?1
                     AND state NOT IN ('deployed', 'failed') LIMIT 1",
                    [episode.0],
                    |r| Ok((r.get(0)?, r.get(1)?)),
                )
                .optional()
                .map_err(|e| self.sql(e))?;
            if let Some((id, state)) = active {
                return Err(refuse(format!("queue entry {id} is still {state}")));
            }
            let now = now_rfc3339();
            conn.execute(
                "INSERT INTO queue (episode_id, state, created_at, updated_at) VALUES (?1, 'queued', ?2, ?2)",
                params![episode.0, now],
            )
            .map_err(|e| self.sql(e))?;
            let id = conn.last_insert_rowid();
            history(self, conn, id, None, QueueState::Queued, None)?;
            Ok(id)
        })?;
        self.queue_entry(QueueEntryId(id))
    }

    /// One queue entry.
    pub fn queue_entry(&self, id: QueueEntryId) -> Result<QueueEntry, StoreError> {
        self.conn()
            .query_row(
                &format!("SELECT {COLUMNS} FROM queue WHERE id = ?1"),
                [id.0],
                |r| Ok(self.entry_row(r)),
            )
            .optional()
            .map_err(|e| self.sql(e))?
            .ok_or_else(|| StoreError::not_found("queue entry", id))?
    }

    /// Queue entries, oldest first; only those in `state` when given.
    pub fn queue_entries(&self, state: Option<QueueState>) -> Result<Vec<QueueEntry>, StoreError> {
        let sql = format!("SELECT {COLUMNS} FROM queue WHERE ?1 IS NULL OR state = ?1 ORDER BY id");
        let mut stmt = self.conn().prepare(&sql).map_err(|e| self.sql(e))?;
        let rows = stmt
            .query_map([state.map(|s| s.as_str())], |r| Ok(self.entry_row(r)))
            .map_err(|e| self.sql(e))?;
        let mut out = Vec::new();
        for row in rows {
            out.push(row.map_err(|e| self.sql(e))??);
        }
        Ok(out)
    }

    /// The entries taken by one export.
    pub fn export_entries(&self, export: ExportId) -> Result<Vec<QueueEntry>, StoreError> {
        Ok(self
            .queue_entries(None)?
            .into_iter()
            .filter(|e| e.export == Some(export))
            .collect())
    }

    /// Moves one entry along the state machine (`to` must be its next state; use
    /// [`fail_queue_entry`](Self::fail_queue_entry) for `failed`).
    pub fn advance_queue_entry(
        &self,
        id: QueueEntryId,
        to: QueueState,
    ) -> Result<QueueEntry, StoreError> {
        self.advance_queue_entries(&[id], to, None)?;
        self.queue_entry(id)
    }

    /// Moves several entries to `to` at once (all or none), recording `bundle` on them when
    /// given (e.g. `trained` with the bundle the trainer registered).
    pub fn advance_queue_entries(
        &self,
        ids: &[QueueEntryId],
        to: QueueState,
        bundle: Option<&str>,
    ) -> Result<(), StoreError> {
        if to == QueueState::Failed {
            return Err(StoreError::Invalid {
                field: "to",
                reason: "use fail_queue_entry, which records the reason".into(),
            });
        }
        if let Some(b) = bundle {
            self.bundle(b)?;
        }
        self.write(|conn| {
            for &id in ids {
                move_entry(self, conn, id, to, None, None)?;
                if let Some(b) = bundle {
                    conn.execute(
                        "UPDATE queue SET bundle_id = ?1 WHERE id = ?2",
                        params![b, id.0],
                    )
                    .map_err(|e| self.sql(e))?;
                }
            }
            Ok(())
        })
    }

    /// Marks an active entry as failed with a reason.
    pub fn fail_queue_entry(
        &self,
        id: QueueEntryId,
        reason: &str,
    ) -> Result<QueueEntry, StoreError> {
        if reason.trim().is_empty() {
            return Err(StoreError::Invalid {
                field: "reason",
                reason: "a failed queue entry needs a reason".into(),
            });
        }
        self.write(|conn| move_entry(self, conn, id, QueueState::Failed, Some(reason), None))?;
        self.queue_entry(id)
    }

    /// Starts a training run on the entries of one training set: moves every `exported` entry
    /// to `training`, all or none, and returns the entries it moved. With `resume` (continuing an
    /// interrupted run) entries already `training` are accepted and left as they are; any other
    /// state refuses the run with [`StoreError::NotTrainable`] and changes nothing.
    pub fn start_training(
        &self,
        ids: &[QueueEntryId],
        resume: bool,
    ) -> Result<Vec<QueueEntryId>, StoreError> {
        self.write(|conn| {
            let mut to_start = Vec::with_capacity(ids.len());
            for &id in ids {
                match entry_state(self, conn, id)? {
                    QueueState::Exported => to_start.push(id),
                    QueueState::Training if resume => {}
                    other => {
                        return Err(StoreError::NotTrainable {
                            entry: id.0,
                            state: other.to_string(),
                            hint: if other == QueueState::Training {
                                " (resume the interrupted run to continue it)".into()
                            } else {
                                String::new()
                            },
                        });
                    }
                }
            }
            for &id in &to_start {
                move_entry(self, conn, id, QueueState::Training, None, None)?;
            }
            Ok(to_start)
        })
    }

    /// Ends a training run that produced the registered bundle `bundle`: moves the entries
    /// `training` → `trained` and records the bundle on them, all or none.
    pub fn finish_training(&self, ids: &[QueueEntryId], bundle: &str) -> Result<(), StoreError> {
        self.advance_queue_entries(ids, QueueState::Trained, Some(bundle))
    }

    /// Ends a training run that failed: marks every entry `failed` with the reason, all or none.
    pub fn fail_training(&self, ids: &[QueueEntryId], reason: &str) -> Result<(), StoreError> {
        if reason.trim().is_empty() {
            return Err(StoreError::Invalid {
                field: "reason",
                reason: "a failed queue entry needs a reason".into(),
            });
        }
        self.write(|conn| {
            for &id in ids {
                move_entry(self, conn, id, QueueState::Failed, Some(reason), None)?;
            }
            Ok(())
        })
    }

    /// Records an export and moves its entries from `queued` to `exported`, atomically.
    pub(crate) fn record_export(
        &self,
        dir: &str,
        dataset_sha256: &str,
        encoder_id: &str,
        entries: &[QueueEntryId],
        n_frames: u64,
    ) -> Result<ExportId, StoreError> {
        self.write(|conn| {
            conn.execute(
                "INSERT INTO exports (dir, dataset_sha256, encoder_id, n_episodes, n_frames, created_at)
                 VALUES (?1, ?2, ?3, ?4, ?5, ?6)",
                params![dir, dataset_sha256, encoder_id, entries.len() as i64, n_frames as i64, now_rfc3339()],
            )
            .map_err(|e| self.sql(e))?;
            let export = ExportId(conn.last_insert_rowid());
            for &id in entries {
                move_entry(self, conn, id, QueueState::Exported, None, Some(export))?;
            }
            Ok(export)
        })
    }

    /// Every export, oldest first.
    pub fn exports(&self) -> Result<Vec<ExportRecord>, StoreError> {
        let mut stmt = self
            .conn()
            .prepare("SELECT id, dir, dataset_sha256, encoder_id, n_episodes, n_frames, created_at FROM exports ORDER BY id")
            .map_err(|e| self.sql(e))?;
        let rows = stmt
            .query_map([], |r| {
                Ok(ExportRecord {
                    id: ExportId(r.get(0)?),
                    dir: r.get(1)?,
                    dataset_sha256: r.get(2)?,
                    encoder_id: r.get(3)?,
                    n_episodes: r.get(4)?,
                    n_frames: r.get::<_, i64>(5)? as u64,
                    created_at: r.get(6)?,
                })
            })
            .map_err(|e| self.sql(e))?;
        rows.collect::<Result<_, _>>().map_err(|e| self.sql(e))
    }

    fn entry_row(&self, r: &Row<'_>) -> Result<QueueEntry, StoreError> {
        let sql = |e| self.sql(e);
        let id: i64 = r.get(0).map_err(sql)?;
        let episode: i64 = r.get(1).map_err(sql)?;
        let state: String = r.get(2).map_err(sql)?;
        let reason: Option<String> = r.get(3).map_err(sql)?;
        let export: Option<i64> = r.get(4).map_err(sql)?;
        let bundle: Option<String> = r.get(5).map_err(sql)?;
        let created_at: String = r.get(6).map_err(sql)?;
        let updated_at: String = r.get(7).map_err(sql)?;
        Ok(QueueEntry {
            id: QueueEntryId(id),
            episode: EpisodeId(episode),
            state: QueueState::parse(&state).ok_or_else(|| StoreError::BadRow {
                table: "queue",
                id,
                detail: format!("unknown state `{state}`"),
            })?,
            reason,
            export: export.map(ExportId),
            bundle,
            created_at,
            updated_at,
        })
    }
}

fn move_entry(
    store: &Store,
    conn: &Connection,
    id: QueueEntryId,
    to: QueueState,
    reason: Option<&str>,
    export: Option<ExportId>,
) -> Result<(), StoreError> {
    let from = entry_state(store, conn, id)?;
    if !from.can_move_to(to) {
        let hint = match from.next() {
            Some(next) => format!(" (from {from} the next state is {next}, or failed)"),
            None => format!(" ({from} is final)"),
        };
        return Err(StoreError::IllegalTransition {
            entry: id.0,
            from: from.to_string(),
            to: to.to_string(),
            hint,
        });
    }
    conn.execute(
        "UPDATE queue SET state = ?1, reason = COALESCE(?2, reason), export_id = COALESCE(?3, export_id), updated_at = ?4 WHERE id = ?5",
        params![to.as_str(), reason, export.map(|e| e.0), now_rfc3339(), id.0],
    )
    .map_err(|e| store.sql(e))?;
    history(store, conn, id.0, Some(from), to, reason)
}

/// The state of one entry, read inside a write transaction.
fn entry_state(
    store: &Store,
    conn: &Connection,
    id: QueueEntryId,
) -> Result<QueueState, StoreError> {
    let current: Option<String> = conn
        .query_row("SELECT state FROM queue WHERE id = ?1", [id.0], |r| {
            r.get(0)
        })
        .optional()
        .map_err(|e| store.sql(e))?;
    let current = current.ok_or_else(|| StoreError::not_found("queue entry", id))?;
    QueueState::parse(&current).ok_or_else(|| StoreError::BadRow {
        table: "queue",
        id: id.0,
        detail: format!("unknown state `{current}`"),
    })
}

/// Moves every `trained` entry trained on `bundle` to `deployed` (inside a write transaction).
pub(super) fn deploy_entries(
    store: &Store,
    conn: &Connection,
    bundle: &str,
) -> Result<Vec<QueueEntryId>, StoreError> {
    let ids: Vec<QueueEntryId> = {
        let mut stmt = conn
            .prepare("SELECT id FROM queue WHERE state = 'trained' AND bundle_id = ?1 ORDER BY id")
            .map_err(|e| store.sql(e))?;
        let rows = stmt
            .query_map([bundle], |r| r.get::<_, i64>(0))
            .map_err(|e| store.sql(e))?;
        rows.map(|r| r.map(QueueEntryId))
            .collect::<Result<_, _>>()
            .map_err(|e| store.sql(e))?
    };
    for &id in &ids {
        move_entry(store, conn, id, QueueState::Deployed, None, None)?;
    }
    Ok(ids)
}

fn history(
    store: &Store,
    conn: &Connection,
    entry: i64,
    from: Option<QueueState>,
    to: QueueState,
    reason: Option<&str>,
) -> Result<(), StoreError> {
    conn.execute(
        "INSERT INTO queue_history (entry_id, from_state, to_state, reason, at) VALUES (?1, ?2, ?3, ?4, ?5)",
        params![entry, from.map(|f| f.as_str()), to.as_str(), reason, now_rfc3339()],
    )
    .map_err(|e| store.sql(e))?;
    Ok(())
}
