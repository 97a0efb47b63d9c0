//! Store operations of the file / store worker, on the sessions crate's SQLite store. Every
//! operation answers with one action; long jobs (export) report progress on the way.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, anyhow, bail};

use sadp_core::LabelSet;
use sadp_panes::episodes::EpisodeRow;
use sadp_panes::queue::{BundleRow, QueueRow};
use sadp_sessions::{EpisodeId, EpisodeReader, QueueState, ReviewState, Store};

use crate::action::Action;
use crate::io_worker::IoCmd;
use crate::report::EpisodeOpened;

/// Author recorded on label revisions and reviews made in the workstation.
const AUTHOR: &str = "operator";

/// The store as the worker uses it (opened lazily, so a locked or broken store is an error in
/// the status line, not a crash at start-up).
pub(crate) struct StoreOps {
    data_dir: PathBuf,
    store: Option<Store>,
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

    /// Runs one command; `progress` reports intermediate states of long jobs.
    pub(crate) fn handle(&mut self, cmd: IoCmd, progress: &dyn Fn(Action)) -> Result<Action> {
        match cmd {
            IoCmd::Register {
                path,
                labels,
                reason,
            } => {
                let store = self.store()?;
                let rec = store
                    .register_episode(&path)
                    .with_context(|| format!("registering {}", path.display()))?;
                store
                    .add_label_revision(rec.id, &labels, AUTHOR, &reason)
                    .with_context(|| format!("saving the first labels of episode {}", rec.id))?;
                Ok(Action::EpisodeSaved(rec.id.to_string()))
            }
            IoCmd::RegisterUnlabelled(path) => {
                let rec = self.store()?.register_episode(&path)?;
                Ok(Action::EpisodeSaved(rec.id.to_string()))
            }
            IoCmd::RecoverUnlisted => {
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
                Ok(if found.is_empty() {
                    Action::Notice(String::new())
                } else {
                    Action::Notice(format!(
                        "registered {} episode file(s) left by an earlier session",
                        found.len()
                    ))
                })
            }
            IoCmd::List => Ok(Action::EpisodesListed(self.rows()?)),
            IoCmd::Open(which) => Ok(Action::EpisodeLoaded(Box::new(self.open_episode(&which)?))),
            IoCmd::SaveLabels(id, labels, reason) => {
                let id = self.resolve(&id)?;
                let rev = self
                    .store()?
                    .add_label_revision(id, &labels, AUTHOR, &reason)?;
                progress(Action::EpisodesListed(self.rows()?));
                Ok(Action::LabelsSaved(rev.revision.to_string()))
            }
            IoCmd::Review(id, accept) => {
                let id = self.resolve(&id)?;
                let state = if accept {
                    ReviewState::Accepted
                } else {
                    ReviewState::Rejected
                };
                self.store()?
                    .set_review(id, state, AUTHOR, "reviewed in sadp-tui")?;
                progress(Action::EpisodesListed(self.rows()?));
                Ok(Action::Reviewed(id.to_string(), state.as_str().to_owned()))
            }
            IoCmd::Queue(id) => {
                let id = self.resolve(&id)?;
                self.store()?.queue_episode(id)?;
                progress(Action::EpisodesListed(self.rows()?));
                let (rows, bundles) = self.queue()?;
                progress(Action::QueueListed(rows, bundles));
                Ok(Action::Notice(format!(
                    "episode {id} queued for retraining"
                )))
            }
            IoCmd::ListQueue => {
                let (rows, bundles) = self.queue()?;
                Ok(Action::QueueListed(rows, bundles))
            }
            IoCmd::Export => self.export(progress),
            IoCmd::Train => bail!(
                "training runs outside the workstation: `sadp-tui train` on the last export \
                 (see docs/OPERATOR.md); the queue shows its progress when you return here"
            ),
            IoCmd::Deploy(id) => {
                let store = self.store()?;
                let b = store.deploy_bundle(&id)?;
                // The queue entries this bundle was trained on are now deployed with it.
                let trained: Vec<_> = store
                    .queue_entries(Some(QueueState::Trained))?
                    .into_iter()
                    .filter(|q| q.bundle.as_deref() == Some(id.as_str()))
                    .map(|q| q.id)
                    .collect();
                store.advance_queue_entries(&trained, QueueState::Deployed, None)?;
                let (rows, bundles) = self.queue()?;
                progress(Action::QueueListed(rows, bundles));
                Ok(Action::Notice(format!(
                    "bundle {} deployed ({})",
                    b.id,
                    b.path.display()
                )))
            }
        }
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

    fn rows(&mut self) -> Result<Vec<EpisodeRow>> {
        let store = self.store()?;
        let queued: Vec<(EpisodeId, QueueState)> = store
            .queue_entries(None)?
            .into_iter()
            .map(|q| (q.episode, q.state))
            .collect();
        Ok(store
            .episodes()?
            .into_iter()
            .map(|e| EpisodeRow {
                id: e.id.to_string(),
                task: e.meta.scene.clone(),
                frames: e.n_frames,
                success: e.meta.success,
                review: e.review.as_str().to_owned(),
                queue: queued
                    .iter()
                    .rev()
                    .find(|(id, _)| *id == e.id)
                    .map(|(_, s)| s.as_str().to_owned())
                    .unwrap_or_default(),
                source: if e.path.to_string_lossy().contains("-teleop") {
                    "teleop".into()
                } else if e.meta.policy.is_some() {
                    "policy".into()
                } else {
                    "script".into()
                },
            })
            .collect())
    }

    fn open_episode(&mut self, which: &str) -> Result<EpisodeOpened> {
        let id = self.resolve(which)?;
        let store = self.store()?;
        let rec = store.episode(id)?;
        let latest = store.latest_labels(id)?;
        let reader = EpisodeReader::open_or_recover(&rec.path)
            .with_context(|| format!("reading {}", rec.path.display()))?;
        let mut scores = Vec::with_capacity(rec.n_frames as usize);
        reader.for_each_step(|s| {
            scores.push(s.frame.p_t);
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
        })
    }

    fn queue(&mut self) -> Result<(Vec<QueueRow>, Vec<BundleRow>)> {
        let store = self.store()?;
        let episodes = store.episodes()?;
        let rows = store
            .queue_entries(None)?
            .into_iter()
            .map(|q| QueueRow {
                episode: q.episode.to_string(),
                task: episodes
                    .iter()
                    .find(|e| e.id == q.episode)
                    .map(|e| e.meta.scene.clone())
                    .unwrap_or_default(),
                state: q.state.as_str().to_owned(),
            })
            .collect();
        let bundles = store
            .bundles()?
            .into_iter()
            .map(|b| BundleRow {
                id: b.id,
                path: b.path.display().to_string(),
                deployed: b.deployed,
            })
            .collect();
        Ok((rows, bundles))
    }

    fn export(&mut self, progress: &dyn Fn(Action)) -> Result<Action> {
        let encoder_dir = PathBuf::from("models/text-encoder");
        let encoder =
            sadp_policy::OnnxTextEncoder::load(&encoder_dir, None).with_context(|| {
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
                let ratio = if p.n_frames == 0 {
                    0.0
                } else {
                    p.frames_done as f64 / p.n_frames as f64
                };
                progress(Action::JobProgress("export".into(), ratio));
            },
        )?;
        progress(Action::JobProgress("export".into(), 1.0));
        let (rows, bundles) = self.queue()?;
        progress(Action::QueueListed(rows, bundles));
        Ok(Action::Exported(report.dir.display().to_string()))
    }
}
