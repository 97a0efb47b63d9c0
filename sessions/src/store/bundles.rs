//! Policy bundles: id, folder, hash, training provenance and which one is deployed.

use std::path::{Path, PathBuf};

use rusqlite::{OptionalExtension, Row, params};

use super::{Store, StoreError, now_rfc3339};
use crate::hash::sha256_path;

/// One registered policy bundle.
#[derive(Debug, Clone, PartialEq)]
pub struct BundleRecord {
    pub id: String,
    /// Absolute path of the bundle folder.
    pub path: PathBuf,
    /// [`crate::sha256_path`] of the folder when registered.
    pub sha256: String,
    /// Training provenance (dataset manifest hash, epochs, seed, git revision, …).
    pub provenance: serde_json::Value,
    pub deployed: bool,
    pub registered_at: String,
}

const COLUMNS: &str = "id, path, sha256, provenance_json, deployed, registered_at";

impl Store {
    /// Registers a bundle folder under `id`, hashing its files. Registering the same id with the
    /// same path and hash again returns the existing record; anything else under a taken id is
    /// refused.
    pub fn register_bundle(
        &self,
        id: &str,
        path: &Path,
        provenance: &serde_json::Value,
    ) -> Result<BundleRecord, StoreError> {
        if id.trim().is_empty() {
            return Err(StoreError::Invalid {
                field: "bundle id",
                reason: "must not be empty".into(),
            });
        }
        let io = |action, source| StoreError::Io {
            path: path.to_path_buf(),
            action,
            source,
        };
        let path = path
            .canonicalize()
            .map_err(|e| io("cannot find the bundle", e))?;
        let sha256 = sha256_path(&path).map_err(|e| io("cannot hash the bundle", e))?;
        let stored = self.store_path(&path);
        let provenance_json = provenance.to_string();
        self.write(|conn| {
            let existing: Option<(String, String)> = conn
                .query_row("SELECT path, sha256 FROM bundles WHERE id = ?1", [id], |r| {
                    Ok((r.get(0)?, r.get(1)?))
                })
                .optional()
                .map_err(|e| self.sql(e))?;
            if let Some((p, h)) = existing {
                if p == stored && h == sha256 {
                    return Ok(());
                }
                return Err(StoreError::Conflict(format!(
                    "bundle id `{id}` is already registered for {p} (sha256 {h})"
                )));
            }
            conn.execute(
                "INSERT INTO bundles (id, path, sha256, provenance_json, registered_at) VALUES (?1, ?2, ?3, ?4, ?5)",
                params![id, stored, sha256, provenance_json, now_rfc3339()],
            )
            .map_err(|e| self.sql(e))?;
            Ok(())
        })?;
        self.bundle(id)
    }

    /// One bundle.
    pub fn bundle(&self, id: &str) -> Result<BundleRecord, StoreError> {
        self.conn()
            .query_row(
                &format!("SELECT {COLUMNS} FROM bundles WHERE id = ?1"),
                [id],
                |r| Ok(self.bundle_row(r)),
            )
            .optional()
            .map_err(|e| self.sql(e))?
            .ok_or_else(|| StoreError::not_found("bundle", id))?
    }

    /// Every bundle, in registration order.
    pub fn bundles(&self) -> Result<Vec<BundleRecord>, StoreError> {
        let mut stmt = self
            .conn()
            .prepare(&format!(
                "SELECT {COLUMNS} FROM bundles ORDER BY registered_at, id"
            ))
            .map_err(|e| self.sql(e))?;
        let rows = stmt
            .query_map([], |r| Ok(self.bundle_row(r)))
            .map_err(|e| self.sql(e))?;
        let mut out = Vec::new();
        for row in rows {
            out.push(row.map_err(|e| self.sql(e))??);
        }
        Ok(out)
    }

    /// Marks `id` as the deployed bundle (and no other) and, in the same transaction, moves the
    /// queue entries trained on it from `trained` to `deployed`.
    pub fn deploy_bundle(&self, id: &str) -> Result<BundleRecord, StoreError> {
        self.bundle(id)?;
        self.write(|conn| {
            conn.execute("UPDATE bundles SET deployed = (id = ?1)", [id])
                .map_err(|e| self.sql(e))?;
            super::queue::deploy_entries(self, conn, id)?;
            Ok(())
        })?;
        self.bundle(id)
    }

    /// The deployed bundle, if any.
    pub fn deployed_bundle(&self) -> Result<Option<BundleRecord>, StoreError> {
        self.conn()
            .query_row(
                &format!("SELECT {COLUMNS} FROM bundles WHERE deployed = 1 LIMIT 1"),
                [],
                |r| Ok(self.bundle_row(r)),
            )
            .optional()
            .map_err(|e| self.sql(e))?
            .transpose()
    }

    fn bundle_row(&self, r: &Row<'_>) -> Result<BundleRecord, StoreError> {
        let sql = |e| self.sql(e);
        let id: String = r.get(0).map_err(sql)?;
        let path: String = r.get(1).map_err(sql)?;
        let sha256: String = r.get(2).map_err(sql)?;
        let provenance_json: String = r.get(3).map_err(sql)?;
        let deployed: bool = r.get(4).map_err(sql)?;
        let registered_at: String = r.get(5).map_err(sql)?;
        let provenance =
            serde_json::from_str(&provenance_json).map_err(|e| StoreError::BadRow {
                table: "bundles",
                id: 0,
                detail: format!("bundle `{id}` provenance_json: {e}"),
            })?;
        Ok(BundleRecord {
            path: self.resolve_path(&path),
            id,
            sha256,
            provenance,
            deployed,
            registered_at,
        })
    }
}
