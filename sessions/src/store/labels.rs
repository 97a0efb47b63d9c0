//! Label revisions: every edit is a new revision (author, time, reason); restoring one copies it
//! into a new revision. Nothing is ever overwritten or deleted.

use std::fmt;

use rusqlite::{OptionalExtension, Row, params};
use sadp_core::{LabelSet, Segment};

use super::episodes::require_author;
use super::{EpisodeId, Store, StoreError, now_rfc3339};

/// Row id of a label revision (unique across episodes).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct RevisionId(pub i64);

impl fmt::Display for RevisionId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.0)
    }
}

/// One saved label set of an episode.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LabelRevision {
    pub id: RevisionId,
    pub episode: EpisodeId,
    /// 1, 2, 3, … within the episode.
    pub revision: u32,
    pub labels: LabelSet,
    pub author: String,
    pub reason: String,
    pub created_at: String,
    /// The revision this one restored, if it is a restore.
    pub restored_from: Option<RevisionId>,
}

const COLUMNS: &str =
    "id, episode_id, revision, labels_json, author, reason, created_at, restored_from";

impl Store {
    /// Saves a new label revision of an episode. The label set must cover the episode's frames.
    pub fn add_label_revision(
        &self,
        episode: EpisodeId,
        labels: &LabelSet,
        author: &str,
        reason: &str,
    ) -> Result<LabelRevision, StoreError> {
        self.insert_revision(episode, labels, author, reason, None)
    }

    /// Validates `segments` against the episode's frame count ([`LabelSet::new`]) and saves
    /// them as a new revision; invalid segments (overlap, gap, …) are refused, nothing written.
    pub fn add_label_segments(
        &self,
        episode: EpisodeId,
        segments: Vec<Segment>,
        author: &str,
        reason: &str,
    ) -> Result<LabelRevision, StoreError> {
        let record = self.episode(episode)?;
        let labels =
            LabelSet::new(record.n_frames, segments).map_err(|source| StoreError::Labels {
                episode: episode.0,
                source,
            })?;
        self.insert_revision(episode, &labels, author, reason, None)
    }

    /// Restores an earlier revision by saving a copy of it as the newest revision.
    pub fn restore_label_revision(
        &self,
        revision: RevisionId,
        author: &str,
        reason: &str,
    ) -> Result<LabelRevision, StoreError> {
        let old = self.label_revision(revision)?;
        self.insert_revision(old.episode, &old.labels, author, reason, Some(revision))
    }

    /// One revision by id.
    pub fn label_revision(&self, id: RevisionId) -> Result<LabelRevision, StoreError> {
        self.conn()
            .query_row(
                &format!("SELECT {COLUMNS} FROM label_revisions WHERE id = ?1"),
                [id.0],
                |r| Ok(self.revision_row(r)),
            )
            .optional()
            .map_err(|e| self.sql(e))?
            .ok_or_else(|| StoreError::not_found("label revision", id))?
    }

    /// Every revision of an episode, oldest first.
    pub fn label_revisions(&self, episode: EpisodeId) -> Result<Vec<LabelRevision>, StoreError> {
        let mut stmt = self
            .conn()
            .prepare(&format!(
                "SELECT {COLUMNS} FROM label_revisions WHERE episode_id = ?1 ORDER BY revision"
            ))
            .map_err(|e| self.sql(e))?;
        let rows = stmt
            .query_map([episode.0], |r| Ok(self.revision_row(r)))
            .map_err(|e| self.sql(e))?;
        let mut out = Vec::new();
        for row in rows {
            out.push(row.map_err(|e| self.sql(e))??);
        }
        Ok(out)
    }

    /// The newest revision of an episode, if it has been labelled.
    pub fn latest_labels(&self, episode: EpisodeId) -> Result<Option<LabelRevision>, StoreError> {
        self.conn()
            .query_row(
                &format!(
                    "SELECT {COLUMNS} FROM label_revisions WHERE episode_id = ?1 ORDER BY revision DESC LIMIT 1"
                ),
                [episode.0],
                |r| Ok(self.revision_row(r)),
            )
            .optional()
            .map_err(|e| self.sql(e))?
            .transpose()
    }

    fn insert_revision(
        &self,
        episode: EpisodeId,
        labels: &LabelSet,
        author: &str,
        reason: &str,
        restored_from: Option<RevisionId>,
    ) -> Result<LabelRevision, StoreError> {
        require_author(author)?;
        let record = self.episode(episode)?;
        if labels.n_frames() != record.n_frames {
            return Err(StoreError::Labels {
                episode: episode.0,
                source: sadp_core::CoreError::InvalidLabels {
                    field: "n_frames".into(),
                    reason: format!(
                        "the label set covers {} frames, the episode has {}",
                        labels.n_frames(),
                        record.n_frames
                    ),
                },
            });
        }
        let json = serde_json::to_string(labels).map_err(|e| StoreError::Invalid {
            field: "labels",
            reason: e.to_string(),
        })?;
        let id = self.write(|conn| {
            let next: u32 = conn
                .query_row(
                    "SELECT COALESCE(MAX(revision), 0) + 1 FROM label_revisions WHERE episode_id = ?1",
                    [episode.0],
                    |r| r.get(0),
                )
                .map_err(|e| self.sql(e))?;
            conn.execute(
                "INSERT INTO label_revisions (episode_id, revision, labels_json, author, reason, created_at, restored_from)
                 VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7)",
                params![episode.0, next, json, author, reason, now_rfc3339(), restored_from.map(|r| r.0)],
            )
            .map_err(|e| self.sql(e))?;
            Ok(conn.last_insert_rowid())
        })?;
        self.label_revision(RevisionId(id))
    }

    fn revision_row(&self, r: &Row<'_>) -> Result<LabelRevision, StoreError> {
        let sql = |e| self.sql(e);
        let id: i64 = r.get(0).map_err(sql)?;
        let episode: i64 = r.get(1).map_err(sql)?;
        let revision: u32 = r.get(2).map_err(sql)?;
        let json: String = r.get(3).map_err(sql)?;
        let author: String = r.get(4).map_err(sql)?;
        let reason: String = r.get(5).map_err(sql)?;
        let created_at: String = r.get(6).map_err(sql)?;
        let restored_from: Option<i64> = r.get(7).map_err(sql)?;
        let labels: LabelSet = serde_json::from_str(&json).map_err(|e| StoreError::BadRow {
            table: "label_revisions",
            id,
            detail: format!("labels_json: {e}"),
        })?;
        Ok(LabelRevision {
            id: RevisionId(id),
            episode: EpisodeId(episode),
            revision,
            labels,
            author,
            reason,
            created_at,
            restored_from: restored_from.map(RevisionId),
        })
    }
}
