//! The file / store worker: a thread that owns the store connection and does every file write
//! and read the UI asks for (register an episode, list, open, save labels, review, queue, export,
//! deploy), reporting back with actions. Episode files themselves are written by the recorder
//! thread (recorder.rs) through [`sink_factory`].

use std::path::{Path, PathBuf};
use std::sync::mpsc::{Receiver, Sender};

use anyhow::{Context, Result};

use sadp_core::{EpisodeMeta, LabelSet};
use sadp_sessions::{EpisodeWriter, EventLevel, StepRecord};

use crate::action::Action;
use crate::recorder::{EpisodeSink, StepData};
use crate::robot_worker::{Report, SinkFactory};

/// What the app asks the store worker to do. Episode ids are store ids; `latest` names the most
/// recently registered episode.
#[derive(Debug, Clone)]
pub(crate) enum IoCmd {
    /// Registers a closed episode file with its first label revision.
    Register {
        path: PathBuf,
        labels: LabelSet,
        reason: String,
    },
    /// Registers a closed episode whose labels could not be built (kept, unreviewed).
    RegisterUnlabelled(PathBuf),
    /// Registers episode files in the data folder the store does not know (a killed session).
    RecoverUnlisted,
    List,
    Open(String),
    SaveLabels(String, LabelSet, String),
    /// Accept (true) or reject (false).
    Review(String, bool),
    Queue(String),
    ListQueue,
    Export,
    Train,
    Deploy(String),
}

/// The episode writer of the sessions crate as a recorder sink.
struct WriterSink(EpisodeWriter);

impl EpisodeSink for WriterSink {
    fn write_step(&mut self, step: StepData) -> Result<()> {
        let record = StepRecord {
            tcp: step.obs.proprio.tcp,
            target_points: step.obs.target_points,
            rgb: step.obs.rgb,
            frame: step.frame,
        };
        self.0.write_step(&record).map_err(Into::into)
    }

    fn write_event(&mut self, t: f64, text: &str, error: bool) -> Result<()> {
        let level = if error {
            EventLevel::Error
        } else {
            EventLevel::Info
        };
        self.0.write_event(t, level, text).map_err(Into::into)
    }

    fn finish(self: Box<Self>, success: Option<bool>) -> Result<PathBuf> {
        Ok(self.0.finish(success)?.path)
    }
}

/// A factory that creates `<data>/episodes/<time>-<scene>[-teleop].mcap` in the recorder.
pub(crate) fn sink_factory(data_dir: PathBuf, teleop: bool) -> SinkFactory {
    Box::new(move |meta: &EpisodeMeta| {
        let dir = data_dir.join("episodes");
        std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
        let stamp = meta.start_time.replace([':', '-'], "");
        let base = format!(
            "{stamp}-{}-s{}{}",
            meta.scene,
            meta.seed,
            if teleop { "-teleop" } else { "" }
        );
        let path = unique_path(&dir, &base);
        let writer = EpisodeWriter::create(&path, meta)
            .with_context(|| format!("creating episode file {}", path.display()))?;
        Ok(Box::new(WriterSink(writer)) as Box<dyn EpisodeSink>)
    })
}

fn unique_path(dir: &Path, base: &str) -> PathBuf {
    let mut path = dir.join(format!("{base}.mcap"));
    let mut n = 1;
    while path.exists() {
        path = dir.join(format!("{base}-{n}.mcap"));
        n += 1;
    }
    path
}

/// Runs the worker until the command channel closes.
pub(crate) fn run(data_dir: PathBuf, rx: Receiver<IoCmd>, tx: Sender<Report>) {
    let send = |action: Action| {
        let _ = tx.send(Report { action, done: true });
    };
    let mut store = crate::store_ops::StoreOps::open(&data_dir);
    for cmd in rx {
        let result = store.handle(cmd, &|a| {
            let _ = tx.send(Report {
                action: a,
                done: false,
            });
        });
        match result {
            Ok(action) => send(action),
            Err(e) => send(Action::WorkerError(format!("{e:#}"))),
        }
    }
}
