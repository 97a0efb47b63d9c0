//! Non-blocking recording: frames go over a bounded channel to a thread that owns the episode
//! writer, so a slow disk does not stall the control loop until [`QUEUE_STEPS`] steps are
//! waiting; then `step` blocks (back-pressure: memory stays bounded, nothing is dropped) and the
//! stall is counted. The first failed write stops the recording and is returned by the next
//! `step`, so the run stops with the cause at once; the file is still closed with every frame
//! written before it.

use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{self, Receiver, SyncSender, TrySendError};
use std::sync::{Arc, OnceLock};
use std::thread::JoinHandle;

use anyhow::{Context, Result, anyhow};

use sadp_core::{Frame, Observation};

/// Steps the recorder queue holds before `step` waits for the disk (about 6 s at 10 Hz; with a
/// 640 × 480 image per step, about 60 MB).
pub(crate) const QUEUE_STEPS: usize = 64;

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

/// What the writer thread shares with the handle.
#[derive(Default)]
struct Status {
    /// The first failed write, in one line.
    failed: OnceLock<String>,
    /// How many times `step` found the queue full and waited.
    stalls: AtomicU64,
}

/// Handle on the background writer thread of one episode.
pub(crate) struct Recorder {
    tx: SyncSender<Msg>,
    status: Arc<Status>,
    thread: Option<JoinHandle<Result<PathBuf>>>,
}

impl Recorder {
    /// Starts the writer thread around `sink`.
    pub(crate) fn start(sink: Box<dyn EpisodeSink>) -> Result<Self> {
        Self::with_capacity(sink, QUEUE_STEPS)
    }

    fn with_capacity(sink: Box<dyn EpisodeSink>, capacity: usize) -> Result<Self> {
        let (tx, rx) = mpsc::sync_channel(capacity);
        let status = Arc::new(Status::default());
        let thread = {
            let status = status.clone();
            std::thread::Builder::new()
                .name("sadp-recorder".into())
                .spawn(move || write_loop(sink, rx, &status))
                .context("starting the recorder thread")?
        };
        Ok(Self {
            tx,
            status,
            thread: Some(thread),
        })
    }

    /// Queues one step; waits only while the queue is full. Fails at once after a write failed.
    pub(crate) fn step(&mut self, step: StepData) -> Result<()> {
        self.check()?;
        let msg = match self.tx.try_send(Msg::Step(Box::new(step))) {
            Ok(()) => return Ok(()),
            Err(TrySendError::Full(msg)) => msg,
            Err(TrySendError::Disconnected(_)) => return Err(self.stopped()),
        };
        // Counted here, written into the episode as an event by the thread (see `write_loop`).
        self.status.stalls.fetch_add(1, Ordering::Relaxed);
        self.tx.send(msg).map_err(|_| self.stopped())
    }

    /// Queues an event (dropped, like steps, once a write failed).
    pub(crate) fn event(&self, t: f64, text: &str, error: bool) {
        let _ = self.tx.send(Msg::Event(t, text.to_owned(), error));
    }

    /// The first write failure, if any.
    fn check(&self) -> Result<()> {
        match self.status.failed.get() {
            Some(e) => Err(anyhow!("recording failed: {e}")),
            None => Ok(()),
        }
    }

    fn stopped(&self) -> anyhow::Error {
        self.check()
            .err()
            .unwrap_or_else(|| anyhow!("the recorder thread stopped"))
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

fn write_loop(
    mut sink: Box<dyn EpisodeSink>,
    rx: Receiver<Msg>,
    status: &Status,
) -> Result<PathBuf> {
    let mut first_error: Option<anyhow::Error> = None;
    let mut success = None;
    let mut stalls_noted = 0;
    for msg in rx {
        if first_error.is_some() {
            // After a failed write nothing more is written; drain until the run finishes.
            if let Msg::Finish(s) = msg {
                success = s;
                break;
            }
            continue;
        }
        let result = match msg {
            Msg::Step(step) => {
                let n = step.frame.step;
                let stalls = status.stalls.load(Ordering::Relaxed);
                let noted = if stalls > stalls_noted {
                    stalls_noted = stalls;
                    let text = format!(
                        "recorder queue full {stalls} time(s) by step {n}: the control loop waited for the disk"
                    );
                    sink.write_event(step.frame.t, &text, true)
                } else {
                    Ok(())
                };
                noted.and_then(|()| {
                    sink.write_step(*step)
                        .with_context(|| format!("writing step {n}"))
                })
            }
            Msg::Event(t, text, error) => sink.write_event(t, &text, error),
            Msg::Finish(s) => {
                success = s;
                break;
            }
        };
        if let Err(e) = result {
            let _ = status.failed.set(format!("{e:#}"));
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

#[cfg(test)]
mod tests {
    use std::sync::Mutex;
    use std::time::{Duration, Instant};

    use super::*;
    use sadp_core::{FrameSource, Pose, Proprio};

    fn step(i: u32) -> StepData {
        StepData {
            frame: Frame {
                step: i,
                t: f64::from(i) * 0.1,
                proprio: vec![0.0; 20],
                action: [0.0; 8],
                subgoal_index: 0,
                p_t: None,
                source: FrameSource::Policy,
            },
            obs: Observation {
                t: 0.0,
                proprio: Proprio {
                    joint_positions: [0.0; 6],
                    joint_velocities: [0.0; 6],
                    tcp: Pose::IDENTITY,
                    gripper: 1.0,
                },
                target_points: Vec::new(),
                rgb: None,
                depth: None,
            },
        }
    }

    /// A sink that reports each step it takes, blocks while `gate` is held, and fails at
    /// `fail_at`.
    struct TestSink {
        taken: mpsc::Sender<u32>,
        gate: Arc<Mutex<()>>,
        fail_at: Option<u32>,
        written: Arc<Mutex<Vec<u32>>>,
    }

    impl EpisodeSink for TestSink {
        fn write_step(&mut self, step: StepData) -> Result<()> {
            let n = step.frame.step;
            let _ = self.taken.send(n);
            let _held = self.gate.lock().unwrap_or_else(|e| e.into_inner());
            if Some(n) == self.fail_at {
                anyhow::bail!("episode file e.mcap: cannot write: No space left on device");
            }
            self.written
                .lock()
                .unwrap_or_else(|e| e.into_inner())
                .push(n);
            Ok(())
        }
        fn write_event(&mut self, _: f64, _: &str, _: bool) -> Result<()> {
            Ok(())
        }
        fn finish(self: Box<Self>, _: Option<bool>) -> Result<PathBuf> {
            Ok(PathBuf::from("e.mcap"))
        }
    }

    fn wait_until(what: &str, mut done: impl FnMut() -> bool) {
        let deadline = Instant::now() + Duration::from_secs(10);
        while !done() {
            assert!(Instant::now() < deadline, "timed out waiting for {what}");
            std::thread::yield_now();
        }
    }

    #[test]
    fn a_failing_write_is_returned_by_the_next_step_and_nothing_after_it_is_written() {
        let (taken, taken_rx) = mpsc::channel();
        let written = Arc::new(Mutex::new(Vec::new()));
        let sink = TestSink {
            taken,
            gate: Arc::default(),
            fail_at: Some(3),
            written: written.clone(),
        };
        let mut rec = Recorder::start(Box::new(sink)).unwrap();
        for i in 0..4 {
            rec.step(step(i)).unwrap();
        }
        // Wait until the writer has tried step 3 (and failed).
        while taken_rx.recv().unwrap() != 3 {}
        wait_until("the failure", || rec.status.failed.get().is_some());
        let err = rec.step(step(4)).unwrap_err().to_string();
        assert!(
            err.contains("recording failed")
                && err.contains("writing step 3")
                && err.contains("No space left"),
            "{err}"
        );
        assert_eq!(err.lines().count(), 1, "{err}");
        let err = rec.finish(None).unwrap_err();
        assert!(format!("{err:#}").contains("e.mcap"), "{err:#}");
        assert_eq!(*written.lock().unwrap(), vec![0, 1, 2]);
    }

    #[test]
    fn a_full_queue_makes_the_step_wait_for_the_disk_and_loses_nothing() {
        let (taken, taken_rx) = mpsc::channel();
        let gate = Arc::new(Mutex::new(()));
        let written = Arc::new(Mutex::new(Vec::new()));
        let sink = TestSink {
            taken,
            gate: gate.clone(),
            fail_at: None,
            written: written.clone(),
        };
        let held = gate.lock().unwrap();
        let mut rec = Recorder::with_capacity(Box::new(sink), 2).unwrap();
        rec.step(step(0)).unwrap();
        // The writer holds step 0 (blocked on the gate, like a stalled disk).
        assert_eq!(taken_rx.recv().unwrap(), 0);
        rec.step(step(1)).unwrap();
        rec.step(step(2)).unwrap();
        assert_eq!(
            rec.status.stalls.load(Ordering::Relaxed),
            0,
            "two steps fit"
        );
        let status = rec.status.clone();
        let producer = std::thread::spawn(move || {
            rec.step(step(3)).unwrap();
            rec
        });
        wait_until("the stall", || status.stalls.load(Ordering::Relaxed) == 1);
        assert!(
            !producer.is_finished(),
            "step 3 waits while the queue is full"
        );
        drop(held);
        let rec = producer.join().unwrap();
        assert_eq!(rec.finish(None).unwrap(), PathBuf::from("e.mcap"));
        assert_eq!(*written.lock().unwrap(), vec![0, 1, 2, 3]);
    }
}
