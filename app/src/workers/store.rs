//! Store operations of the file / store worker, on the sessions crate's SQLite store. Each
//! returns data (store records, ids); the io worker turns them into events and the app builds
//! pane rows from them. The queue's state machine lives in the store (`sadp_sessions::Store`).

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, anyhow, bail};

use sadp_core::LabelSet;
use sadp_sessions::{BundleRecord, EpisodeId, EpisodeReader, ReviewState, Store};

use crate::report::{EpisodeOpened, Listing};

/// Author recorded on label revisions and reviews made in the workstation.
const AUTHOR: &str = "operator";

/// The store as the worker uses it (opened lazily, so a locked or broken store is an error in
/// the status line, not a crash at start-up).
pub(crate) struct StoreOps {
    data_dir: PathBuf,
    store: Option<Store>,
}

/// Registers a closed episode file in `store` with its first label revision, by `author` for
/// `reason` (the workstation's saves, `generate`, `eval --record`).
pub(crate) fn register_labelled(
    store: &Store,
    path: &Path,
    labels: &LabelSet,
    author: &str,
    reason: &str,
) -> Result<EpisodeId> {
    let rec = store
        .register_episode(path)
        .with_context(|| format!("registering {}", path.display()))?;
    store
        .add_label_revision(rec.id, labels, author, reason)
        .with_context(|| format!("saving the first labels of episode {}", rec.id))?;
    Ok(rec.id)
}

impl StoreOps {
    /// Prepares the store in `data_dir` (opened on first use).
    pub(crate) fn open(data_dir: &Path) -> Self {
        Self {
            data_dir: data_dir.to_path_buf(),
            store: None,
        }
    }

    fn store(&mut self) -> Result<&Store> {
        if self.store.is_none() {
            let s = Store::open(&self.data_dir)
                .with_context(|| format!("opening the store in {}", self.data_dir.display()))?;
            self.store = Some(s);
        }
        self.store.as_ref().ok_or_else(|| anyhow!("store not open"))
    }

    /// Registers a closed episode file with its first label revision.
    pub(crate) fn register(
        &mut self,
        path: &Path,
        labels: &LabelSet,
        reason: &str,
    ) -> Result<EpisodeId> {
        register_labelled(self.store()?, path, labels, AUTHOR, reason)
    }

    /// Registers a closed episode without labels.
    pub(crate) fn register_unlabelled(&mut self, path: &Path) -> Result<EpisodeId> {
        Ok(self.store()?.register_episode(path)?.id)
    }

    /// Registers the episode files the store does not know; how many.
    pub(crate) fn recover_unlisted(&mut self) -> Result<usize> {
        let found = self.store()?.register_unlisted()?;
        let failed: Vec<String> = found
            .iter()
            .filter_map(|(p, r)| r.as_ref().err().map(|e| format!("{}: {e}", p.display())))
            .collect();
        if let Some(first) = failed.first() {
            bail!(
                "{} episode file(s) could not be registered; first: {first}",
                failed.len()
            );
        }
        Ok(found.len())
    }

    /// Episodes, queue entries and bundles.
    pub(crate) fn listing(&mut self) -> Result<Listing> {
        let store = self.store()?;
        Ok(Listing {
            episodes: store.episodes()?,
            queue: store.queue_entries(None)?,
            bundles: store.bundles()?,
        })
    }

    /// Saves a label revision; its number.
    pub(crate) fn save_labels(
        &mut self,
        which: &str,
        labels: &LabelSet,
        reason: &str,
    ) -> Result<String> {
        let id = self.resolve(which)?;
        let rev = self
            .store()?
            .add_label_revision(id, labels, AUTHOR, reason)?;
        Ok(rev.revision.to_string())
    }

    /// Accepts or rejects an episode.
    pub(crate) fn review(&mut self, which: &str, accept: bool) -> Result<(EpisodeId, ReviewState)> {
        let id = self.resolve(which)?;
        let state = if accept {
            ReviewState::Accepted
        } else {
            ReviewState::Rejected
        };
        self.store()?
            .set_review(id, state, AUTHOR, "reviewed in sadp-tui")?;
        Ok((id, state))
    }

    /// Records the operator's verdict on an episode's success (the store's record).
    pub(crate) fn set_success(&mut self, which: &str, success: bool) -> Result<EpisodeId> {
        let id = self.resolve(which)?;
        self.store()?.set_success(id, Some(success), AUTHOR)?;
        Ok(id)
    }

    /// Queues an episode for retraining.
    pub(crate) fn queue(&mut self, which: &str) -> Result<EpisodeId> {
        let id = self.resolve(which)?;
        self.store()?.queue_episode(id)?;
        Ok(id)
    }

    /// Deploys a bundle (the store moves its trained queue entries to deployed).
    pub(crate) fn deploy(&mut self, id: &str) -> Result<BundleRecord> {
        Ok(self.store()?.deploy_bundle(id)?)
    }

    /// `latest` or a store id.
    fn resolve(&mut self, which: &str) -> Result<EpisodeId> {
        if which == "latest" {
            let eps = self.store()?.episodes()?;
            return eps
                .last()
                .map(|e| e.id)
                .ok_or_else(|| anyhow!("the store has no episodes yet"));
        }
        which
            .trim_start_matches('#')
            .parse::<i64>()
            .map(EpisodeId)
            .map_err(|_| anyhow!("episode {which:?}: expected `latest` or a store id"))
    }

    /// Reads an episode for annotation: its latest labels (or one segment) and recorded p_t.
    pub(crate) fn open_episode(&mut self, which: &str) -> Result<EpisodeOpened> {
        let id = self.resolve(which)?;
        let store = self.store()?;
        let rec = store.episode(id)?;
        let latest = store.latest_labels(id)?;
        let reader = EpisodeReader::open_or_recover(&rec.path)
            .with_context(|| format!("reading {}", rec.path.display()))?;
        let mut scores = Vec::with_capacity(rec.n_frames as usize);
        let mut operator = Vec::with_capacity(rec.n_frames as usize);
        reader.for_each_step(|s| {
            scores.push(s.frame.p_t);
            operator.push(s.frame.source == sadp_core::FrameSource::Teleop);
            Ok(())
        })?;
        let (labels, revision) = match latest {
            Some(rev) => (rev.labels, rev.revision.to_string()),
            None => (
                LabelSet::new(
                    rec.n_frames.max(1),
                    vec![sadp_core::Segment::new(
                        rec.meta.plan.subgoals[0].text.clone(),
                        0,
                        rec.n_frames.max(1) - 1,
                    )],
                )?,
                "none".into(),
            ),
        };
        Ok(EpisodeOpened {
            id: id.to_string(),
            task: rec.meta.scene.clone(),
            labels,
            revision,
            review: rec.review.as_str().to_owned(),
            scores,
            operator,
        })
    }

    /// Exports the queue as a training set; `progress` gets the done ratio. Its folder.
    pub(crate) fn export(&mut self, progress: &dyn Fn(f64)) -> Result<PathBuf> {
        let assets = crate::assets::current();
        let encoder_dir = assets.text_encoder()?;
        let ort = assets.ort_dylib();
        let encoder = sadp_policy::OnnxTextEncoder::load(&encoder_dir, ort.as_deref())
            .with_context(|| {
                format!(
                    "loading the text encoder from {} (make setup exports it)",
                    encoder_dir.display()
                )
            })?;
        let out = self
            .data_dir
            .join("exports")
            .join(crate::time::rfc3339_now().replace([':', '-'], ""));
        let store = self.store()?;
        let report = sadp_sessions::export_training_set(
            store,
            &out,
            &encoder,
            &mut |p: sadp_sessions::ExportProgress| {
                progress(if p.n_frames == 0 {
                    0.0
                } else {
                    p.frames_done as f64 / p.n_frames as f64
                });
            },
        )?;
        Ok(report.dir)
    }
}
