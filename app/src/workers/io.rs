//! The file / store worker: a thread that owns the store connection and does every store read
//! and write the UI asks for (register an episode, list, open, save labels, review, queue,
//! export, deploy), answering each command with one final [`Event`]. Episode files themselves
//! are written by the recorder thread (recorder.rs) through [`super::sink::sink_factory`].

use std::path::PathBuf;
use std::sync::mpsc::{Receiver, Sender};

use anyhow::Result;

use sadp_core::LabelSet;

use super::store::StoreOps;
use crate::report::{Event, Report};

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
    /// The operator's verdict on an episode's success.
    SetSuccess(String, bool),
    Queue(String),
    ListQueue,
    Export,
    Deploy(String),
}

/// Runs the worker until the command channel closes.
pub(crate) fn run(data_dir: PathBuf, rx: Receiver<IoCmd>, tx: Sender<Report>) {
    let mut store = StoreOps::open(&data_dir);
    for cmd in rx {
        let progress = |e: Event| {
            let _ = tx.send(Report::progress(e));
        };
        let event = handle(&mut store, cmd, &progress)
            .unwrap_or_else(|e| Event::WorkerError(format!("{e:#}")));
        let _ = tx.send(Report::done(event));
    }
}

/// Runs one command; `progress` reports intermediate states (fresh lists, export progress).
fn handle(store: &mut StoreOps, cmd: IoCmd, progress: &dyn Fn(Event)) -> Result<Event> {
    Ok(match cmd {
        IoCmd::Register {
            path,
            labels,
            reason,
        } => Event::EpisodeSaved(store.register(&path, &labels, &reason)?.to_string()),
        IoCmd::RegisterUnlabelled(path) => {
            Event::EpisodeSaved(store.register_unlabelled(&path)?.to_string())
        }
        IoCmd::RecoverUnlisted => match store.recover_unlisted()? {
            0 => Event::Notice(String::new()),
            n => Event::Notice(format!(
                "registered {n} episode file(s) left by an earlier session"
            )),
        },
        IoCmd::List => Event::EpisodesListed(store.listing()?),
        IoCmd::Open(which) => Event::EpisodeLoaded(Box::new(store.open_episode(&which)?)),
        IoCmd::SaveLabels(id, labels, reason) => {
            let rev = store.save_labels(&id, &labels, &reason)?;
            progress(Event::EpisodesListed(store.listing()?));
            Event::LabelsSaved(rev)
        }
        IoCmd::Review(id, accept) => {
            let (id, state) = store.review(&id, accept)?;
            progress(Event::EpisodesListed(store.listing()?));
            Event::Reviewed(id.to_string(), state.as_str().to_owned())
        }
        IoCmd::SetSuccess(id, success) => {
            let id = store.set_success(&id, success)?;
            progress(Event::EpisodesListed(store.listing()?));
            Event::Notice(format!(
                "episode {id} marked {} by the operator",
                if success { "a success" } else { "a failure" }
            ))
        }
        IoCmd::Queue(id) => {
            let id = store.queue(&id)?;
            let listing = store.listing()?;
            progress(Event::EpisodesListed(listing.clone()));
            progress(Event::QueueListed(listing));
            Event::Notice(format!("episode {id} queued for retraining"))
        }
        IoCmd::ListQueue => Event::QueueListed(store.listing()?),
        IoCmd::Export => {
            let dir = store.export(&|ratio| {
                progress(Event::JobProgress("export".into(), ratio));
            })?;
            progress(Event::JobProgress("export".into(), 1.0));
            progress(Event::QueueListed(store.listing()?));
            Event::Exported(dir.display().to_string())
        }
        IoCmd::Deploy(id) => {
            let b = store.deploy(&id)?;
            progress(Event::QueueListed(store.listing()?));
            Event::Notice(format!("bundle {} deployed ({})", b.id, b.path.display()))
        }
    })
}
