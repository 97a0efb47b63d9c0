//! Non-blocking recording: frames go over a channel to a thread that owns the episode writer, so
//! a slow disk never stalls the control loop. Nothing recorded is lost: the thread writes every
//! frame it receives, and an error is reported when the episode is finished.

use std::path::PathBuf;
use std::sync::mpsc::{self, Receiver, Sender};
use std::thread::JoinHandle;

use anyhow::{Context, Result, anyhow};

use sadp_core::{Frame, Observation};

/// What one step records besides the frame.
pub(crate) struct StepData {
    pub(crate) frame: Frame,
    pub(crate) obs: Observation,
}

/// Where a recording goes (the sessions crate's episode writer behind an adapter).
pub(crate) trait EpisodeSink: Send {
    /// Writes one control step.
    fn write_step(&mut self, step: StepData) -> Result<()>;
    /// Writes an event (`/sadp/events`).
    fn write_event(&mut self, t: f64, text: &str, error: bool) -> Result<()>;
    /// Closes the file (summary, indexes) and returns its path.
    fn finish(self: Box<Self>, success: Option<bool>) -> Result<PathBuf>;
}

enum Msg {
    Step(Box<StepData>),
    Event(f64, String, bool),
    Finish(Option<bool>),
}

/// Handle on the background writer thread of one episode.
pub(crate) struct Recorder {
    tx: Sender<Msg>,
    thread: Option<JoinHandle<Result<PathBuf>>>,
}

impl Recorder {
    /// Starts the writer thread around `sink`.
    pub(crate) fn start(sink: Box<dyn EpisodeSink>) -> Result<Self> {
        let (tx, rx) = mpsc::channel();
        let thread = std::thread::Builder::new()
            .name("sadp-recorder".into())
            .spawn(move || write_loop(sink, rx))
            .context("starting the recorder thread")?;
        Ok(Self {
            tx,
            thread: Some(thread),
        })
    }

    /// Queues one step (never blocks on disk).
    pub(crate) fn step(&mut self, step: StepData) -> Result<()> {
        self.tx
            .send(Msg::Step(Box::new(step)))
            .map_err(|_| anyhow!("the recorder thread stopped; see the error when saving"))
    }

    /// Queues an event.
    pub(crate) fn event(&self, t: f64, text: &str, error: bool) {
        let _ = self.tx.send(Msg::Event(t, text.to_owned(), error));
    }

    /// Closes the episode: waits for the thread to write everything and returns the file path.
    pub(crate) fn finish(mut self, success: Option<bool>) -> Result<PathBuf> {
        let _ = self.tx.send(Msg::Finish(success));
        let thread = self
            .thread
            .take()
            .ok_or_else(|| anyhow!("recorder already finished"))?;
        thread
            .join()
            .map_err(|_| anyhow!("the recorder thread panicked"))?
    }
}

fn write_loop(mut sink: Box<dyn EpisodeSink>, rx: Receiver<Msg>) -> Result<PathBuf> {
    let mut first_error: Option<anyhow::Error> = None;
    let mut success = None;
    for msg in rx {
        let result = match msg {
            Msg::Step(step) => sink.write_step(*step),
            Msg::Event(t, text, error) => sink.write_event(t, &text, error),
            Msg::Finish(s) => {
                success = s;
                break;
            }
        };
        if let Err(e) = result
            && first_error.is_none()
        {
            first_error = Some(e);
        }
    }
    // Close the file even after an error, so every frame written so far stays readable.
    let path = sink.finish(success)?;
    match first_error {
        Some(e) => Err(e.context(format!("recording {}", path.display()))),
        None => Ok(path),
    }
}
