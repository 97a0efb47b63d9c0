//! What workers report back to the app: [`Event`]s, carried by [`Report`]s over one channel.
//! User actions ([`Action`]) and worker events are separate types: `AppState::update` handles
//! the first, `AppState::on_event` the second.

use std::path::PathBuf;

use sadp_core::{FrameSource, LabelSet, Plan};
use sadp_sessions::{BundleRecord, EpisodeRecord, QueueEntry};

use crate::action::Action;

/// A worker's message to the app: an event, and whether it ends the command it answers.
pub(crate) struct Report {
    pub(crate) event: Event,
    pub(crate) done: bool,
}

impl Report {
    /// The final report of a command.
    pub(crate) fn done(event: Event) -> Self {
        Self { event, done: true }
    }

    /// A report on the way (progress, a step of a run, a gamepad button).
    pub(crate) fn progress(event: Event) -> Self {
        Self { event, done: false }
    }
}

/// Everything a worker (robot, store, planner, gamepad) can tell the app.
#[derive(Debug)]
pub(crate) enum Event {
    /// A user action from an input device that is not the keyboard (the gamepad).
    Input(Action),
    PlanReady(Result<Plan, String>),
    PolicyStatus(PolicyReport),
    Stepped(Box<StepReport>),
    RunStopped(String),
    RobotReady(String),
    /// The robot recovered from a stop or fault (the operator's recover).
    Recovered(String),
    /// A subgoal end was marked at this frame; the next active subgoal.
    Marked(u32, Option<usize>),
    /// Who drives the episode now (true: the operator took over; false: handed back to the
    /// policy), after this many recorded steps.
    Control {
        operator: bool,
        step: u32,
    },
    /// The robot's judge's verdict on the task when a run of steps ended (true: achieved).
    Judged(bool),
    /// The episode file was closed: its frames, who drove it, and the success it records (the
    /// operator's, else the judge's; None: nobody judged it).
    EpisodeClosed {
        path: PathBuf,
        frames: u32,
        source: FrameSource,
        success: Option<bool>,
    },
    /// The store id of the registered episode.
    EpisodeSaved(String),
    EpisodesListed(Listing),
    EpisodeLoaded(Box<EpisodeOpened>),
    QueueListed(Listing),
    /// A long job's progress: its label and the done ratio.
    JobProgress(String, f64),
    /// The new label revision.
    LabelsSaved(String),
    /// Episode id and its new review state.
    Reviewed(String, String),
    /// The folder of the exported training set.
    Exported(String),
    Notice(String),
    /// SIGINT / SIGTERM / SIGHUP arrived (its name): stop, save the open episode, exit.
    Signal(String),
    DeviceStatus(String),
    /// The camera pipeline's answer to a perception command.
    Perception(PerceptionReport),
    WorkerError(String),
}

/// What the robot worker says about the camera pipeline (docs/OPERATOR.md, "Perception").
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum PerceptionReport {
    /// The robot has no camera pipeline: why, and where its target points come from.
    NoCamera(String),
    /// The clusters of a frame and the picks among them; `note`: what the command did (a pick,
    /// recorded as an event of the episode).
    Listing {
        listing: sadp_perception::PerceptionListing,
        note: Option<String>,
    },
    /// Every pick was forgotten (no frame to list yet): the line recorded.
    Cleared(String),
    /// The capture failed (no camera, a stale frame): the pipeline's one line.
    Failed(String),
    /// The pick was refused (no such cluster): why; nothing changed.
    Refused(String),
}

/// What the robot worker says about the policy.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum PolicyReport {
    /// Loaded: which bundle (where it came from and what it is), its tau, and a line the
    /// operator should see about the choice (the multi-task fallback, …).
    Loaded {
        line: String,
        tau: f32,
        note: Option<String>,
    },
    /// The bundle could not be chosen or loaded: one line naming the file and the field.
    Failed(String),
}

/// The store's episodes, retraining queue and bundles, as the store worker read them (the app
/// builds the pane rows, see `rows.rs`).
#[derive(Debug, Clone, Default, PartialEq)]
pub(crate) struct Listing {
    pub(crate) episodes: Vec<EpisodeRecord>,
    pub(crate) queue: Vec<QueueEntry>,
    pub(crate) bundles: Vec<BundleRecord>,
}

/// The outcome of one control step (DESIGN.md §3), as shown in the rollout pane.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct StepReport {
    /// Step index of the recorded frame (0-based).
    pub(crate) step: u32,
    /// Subgoal active when the action was computed.
    pub(crate) subgoal: usize,
    /// Subgoal active after the switcher ran (None once the last one finished).
    pub(crate) next_subgoal: Option<usize>,
    pub(crate) p_t: Option<f32>,
    pub(crate) action: [f32; 8],
    pub(crate) latency_ms: f64,
    /// Who drove the step (the policy, the operator's teleop, a script).
    pub(crate) source: sadp_core::FrameSource,
    /// Clamps the robot applied to the commanded action.
    pub(crate) clamped: Vec<String>,
}

/// An episode opened for annotation.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct EpisodeOpened {
    pub(crate) id: String,
    pub(crate) task: String,
    pub(crate) labels: LabelSet,
    pub(crate) revision: String,
    pub(crate) review: String,
    /// Recorded p_t per frame (None where no policy scored the frame).
    pub(crate) scores: Vec<Option<f32>>,
    /// Per frame: whether the operator drove it (source `teleop`).
    pub(crate) operator: Vec<bool>,
}
