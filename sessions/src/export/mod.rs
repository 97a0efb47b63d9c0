//! Training-set export (DESIGN.md §4.5): the latest label revision of every queued episode,
//! streamed episode by episode into `dataset.safetensors` + `manifest.json`; the queue entries
//! then move to `exported`. Memory holds the texts, their embeddings and one episode.

mod manifest;
mod plan;
mod safetensors;

use std::fs::File;
use std::path::{Path, PathBuf};

use sadp_core::TextEncoder;

use crate::{EpisodeError, ExportId, Store, StoreError};

pub use manifest::{
    EncoderInfo, MANIFEST_FORMAT, MANIFEST_VERSION, Manifest, ManifestEpisode, ManifestSegment,
    TensorInfo,
};

/// File name of the tensors in an export folder.
pub const DATASET_FILE: &str = "dataset.safetensors";
/// File name of the manifest in an export folder.
pub const MANIFEST_FILE: &str = "manifest.json";
/// Points per frame after farthest point sampling.
pub const EXPORT_POINTS: usize = 512;

/// Why an export failed. Nothing in the store changes and no dataset is left behind.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ExportError {
    #[error("{0}")]
    Store(#[from] StoreError),
    #[error("{0}")]
    Episode(#[from] EpisodeError),
    /// The queue holds no `queued` entry.
    #[error("export: the retraining queue has no queued episode")]
    NothingQueued,
    /// A queued episode is not ready (not accepted, unlabelled, labels out of date, file changed).
    #[error("export: queue entry {entry} (episode {episode}): {reason}")]
    NotReady {
        entry: i64,
        episode: i64,
        reason: String,
    },
    /// A frame that cannot become a training row.
    #[error("export: episode {episode} ({}) frame {frame}: {reason}", path.display())]
    BadFrame {
        episode: i64,
        path: PathBuf,
        frame: u64,
        reason: String,
    },
    /// The text encoder failed or returned something unusable.
    #[error("export: text encoder {id}: {reason}")]
    Encoder { id: String, reason: String },
    /// The output folder already holds a training set.
    #[error("export: {} already exists (exports are never overwritten; pick a new --out)", path.display())]
    Exists { path: PathBuf },
    #[error("export: {}: {action}: {source}", path.display())]
    Io {
        path: PathBuf,
        action: &'static str,
        source: std::io::Error,
    },
}

/// Progress of a running export.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ExportProgress {
    /// Episodes written so far.
    pub episodes_done: usize,
    pub n_episodes: usize,
    pub frames_done: u64,
    pub n_frames: u64,
}

/// What an export produced.
#[derive(Debug, Clone, PartialEq)]
pub struct ExportReport {
    pub export: ExportId,
    pub dir: PathBuf,
    pub dataset: PathBuf,
    pub manifest_path: PathBuf,
    pub manifest: Manifest,
}

/// Exports every `queued` entry of the store's retraining queue into `out_dir`.
///
/// Every queued episode must be `accepted` and labelled: an unreviewed or rejected one makes the
/// whole export fail (naming it) before anything is written, so a training set never silently
/// leaves part of the queue behind. Texts (task instructions, subgoal texts) are embedded once by
/// `encoder`; points are FPS-sampled to [`EXPORT_POINTS`]. On success the entries are `exported`.
pub fn export_training_set(
    store: &Store,
    out_dir: &Path,
    encoder: &dyn TextEncoder,
    progress: &mut dyn FnMut(ExportProgress),
) -> Result<ExportReport, ExportError> {
    let io = |path: &Path, action, source| ExportError::Io {
        path: path.to_path_buf(),
        action,
        source,
    };
    let plan = plan::ExportPlan::build(store, encoder)?;
    std::fs::create_dir_all(out_dir).map_err(|e| io(out_dir, "cannot create", e))?;
    let out_dir = out_dir
        .canonicalize()
        .map_err(|e| io(out_dir, "cannot resolve", e))?;
    let dataset = out_dir.join(DATASET_FILE);
    let manifest_path = out_dir.join(MANIFEST_FILE);
    for p in [&dataset, &manifest_path] {
        if p.exists() {
            return Err(ExportError::Exists { path: p.clone() });
        }
    }
    let partial = out_dir.join(format!("{DATASET_FILE}.partial"));
    let result = (|| {
        let mut file = File::create(&partial).map_err(|e| io(&partial, "cannot create", e))?;
        let sources = plan.write_tensors(&mut file, &partial, progress)?;
        file.sync_all()
            .map_err(|e| io(&partial, "cannot sync", e))?;
        drop(file);
        let sha = crate::sha256_file(&partial).map_err(|e| io(&partial, "cannot hash", e))?;
        std::fs::rename(&partial, &dataset).map_err(|e| io(&dataset, "cannot rename", e))?;
        sadp_core::durable::sync_dir(&out_dir).map_err(|e| io(&out_dir, "cannot sync", e))?;
        let manifest = plan.manifest(store, &sha, &sources);
        let json = serde_json::to_string_pretty(&manifest).map_err(|e| ExportError::Io {
            path: manifest_path.clone(),
            action: "cannot serialise",
            source: std::io::Error::other(e),
        })?;
        // The manifest appears whole or not at all (temp + fsync + rename + folder fsync).
        sadp_core::durable::write_atomic(&manifest_path, json.as_bytes())
            .map_err(|e| io(&manifest_path, "cannot write", e))?;
        let export = store.record_export(
            &out_dir.to_string_lossy(),
            &sha,
            encoder.id(),
            &plan.entry_ids(),
            manifest.n_frames,
        )?;
        Ok((export, manifest))
    })();
    match result {
        Ok((export, manifest)) => Ok(ExportReport {
            export,
            dir: out_dir,
            dataset,
            manifest_path,
            manifest,
        }),
        Err(e) => {
            // Nothing may look like an export that the store does not know about.
            let _ = std::fs::remove_file(&partial);
            if !matches!(e, ExportError::Exists { .. }) {
                let _ = std::fs::remove_file(&dataset);
                let _ = std::fs::remove_file(&manifest_path);
            }
            Err(e)
        }
    }
}
