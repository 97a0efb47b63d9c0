//! The one `Action` enum: every state change of the workstation — a key press, a gamepad button,
//! a headless script line, a worker's report — is an `Action` handled by `AppState::update`.
//!
//! Bindable actions deserialize from snake_case (keymap TOML values and script lines); the ones
//! workers send back are `#[serde(skip)]` and cannot be typed.

use serde::Deserialize;

use crate::report::{EpisodeOpened, StepReport};
use sadp_panes::episodes::EpisodeRow;
use sadp_panes::queue::{BundleRow, QueueRow};

/// A tab of the workstation (script form: `screen rollout`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub(crate) enum ScreenName {
    Plan,
    Rollout,
    Teleop,
    Episodes,
    Annotate,
    Queue,
}

/// Everything that can happen in the workstation. Indices in scripts are 1-based, as on screen.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub(crate) enum Action {
    // ── global ──
    Quit,
    Screen(ScreenName),
    NextScreen,
    PrevScreen,
    /// Headless: write the screen as text to `<snapshots>/<name>.txt`.
    Snapshot(String),
    /// Clears the status message.
    Dismiss,

    // ── text input (task, reword, filter) ──
    /// Starts typing the instruction.
    EditTask,
    InputSubmit,
    InputCancel,
    InputBackspace,
    #[serde(skip)]
    InputChar(char),

    // ── task and plan ──
    SetTask(String),
    /// Asks the planner for a plan of the current instruction.
    Plan,
    PlanUp,
    PlanDown,
    /// Starts rewording the selected subgoal.
    PlanEditSelected,
    /// Inserts a copy of the selected subgoal after it and starts rewording it.
    PlanInsertAfterSelected,
    PlanDeleteSelected,
    PlanMoveSelectedUp,
    PlanMoveSelectedDown,
    /// `plan_reword 2 "grasp the can"`.
    PlanReword(usize, String),
    /// `plan_insert 3 "check the grasp"`: inserts at position 3 (primitive and target copied
    /// from the subgoal it follows).
    PlanInsert(usize, String),
    PlanDelete(usize),
    /// `plan_move 3 -1`: moves subgoal 3 up by one.
    PlanMove(usize, i64),
    PlanAccept,

    // ── rollout ──
    /// Runs `n` control steps (policy if loaded, else the scripted executor is not used: a
    /// hold-still action; see docs/SCRIPTS.md).
    Step(u32),
    StepOnce,
    Run,
    Pause,
    /// Runs until the last subgoal finishes or `n` steps have run.
    RunUntilDone(u32),
    Reset,
    Estop,
    ForceSwitch,
    ToggleHold,
    SetTau(f32),
    TauUp,
    TauDown,
    /// Closes the episode being recorded and registers it in the store.
    SaveEpisode,
    /// Closes and registers the episode marked as failed.
    SaveEpisodeFailed,
    /// `load_policy "policies/default"`.
    LoadPolicy(String),

    // ── teleop ──
    /// Starts a teleop demonstration (resets the scene, recording on).
    TeleopStart,
    /// `twist vx vy vz wx wy wz`: sets the commanded twist (m/s, rad/s).
    Twist(f32, f32, f32, f32, f32, f32),
    /// Applies the current twist for `n` control steps.
    TeleopStep(u32),
    /// Keyboard jog: one step along an axis (`x+`, `x-`, `y+`, `y-`, `z+`, `z-`, `yaw+`, `yaw-`).
    Jog(String),
    GripperToggle,
    /// Marks the current frame as the end of the current subgoal.
    MarkSubgoalEnd,
    /// Removes the last mark.
    Unmark,
    /// Saves the demonstration with the marks as its label revision.
    TeleopFinish,

    // ── episodes ──
    RefreshEpisodes,
    EpisodeUp,
    EpisodeDown,
    /// `open_episode latest` or `open_episode 12` (store id).
    OpenEpisode(String),
    OpenSelected,
    EditFilter,
    /// `filter teleop`; empty to clear.
    Filter(String),
    EpisodeAccept,
    EpisodeReject,
    QueueEpisode,

    // ── annotation ──
    /// Moves the frame cursor by `n` frames.
    Cursor(i64),
    BoundaryNext,
    BoundaryPrev,
    /// `boundary_move 2 -3`: moves the end of segment 2 three frames earlier.
    BoundaryMove(usize, i64),
    /// Moves the selected boundary by `n` frames.
    BoundaryNudge(i64),
    BoundaryToCursor,
    /// `rename_segment 2 "lift it"`.
    RenameSegment(usize, String),
    Undo,
    Redo,
    /// Saves the edited labels as a new revision.
    LabelsSave,

    // ── queue ──
    Export,
    Train,
    BundleUp,
    BundleDown,
    DeploySelected,

    // ── worker reports (not bindable) ──
    #[serde(skip)]
    PlanReady(Result<sadp_core::Plan, String>),
    #[serde(skip)]
    PolicyStatus(PolicyReport),
    #[serde(skip)]
    Stepped(Box<StepReport>),
    #[serde(skip)]
    RunStopped(String),
    #[serde(skip)]
    RobotReady(String),
    #[serde(skip)]
    Marked(u32, Option<usize>),
    #[serde(skip)]
    EpisodeClosed(std::path::PathBuf, u32, sadp_core::FrameSource),
    #[serde(skip)]
    EpisodeSaved(String),
    #[serde(skip)]
    EpisodesListed(Vec<EpisodeRow>),
    #[serde(skip)]
    EpisodeLoaded(Box<EpisodeOpened>),
    #[serde(skip)]
    QueueListed(Vec<QueueRow>, Vec<BundleRow>),
    #[serde(skip)]
    JobProgress(String, f64),
    #[serde(skip)]
    LabelsSaved(String),
    #[serde(skip)]
    Reviewed(String, String),
    #[serde(skip)]
    Exported(String),
    #[serde(skip)]
    Notice(String),
    #[serde(skip)]
    DeviceStatus(String),
    #[serde(skip)]
    WorkerError(String),
}

/// What the robot worker says about the policy.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum PolicyReport {
    /// Description and the bundle's tau.
    Loaded(String, f32),
    Missing(String),
}

/// The snake_case name of an action with its arguments (`jog x-`, `cursor -10`), for help lines
/// and the status line.
pub(crate) fn label(action: &Action) -> String {
    let debug = format!("{action:?}");
    let (name, args) = match debug.find('(') {
        Some(i) => (&debug[..i], debug[i + 1..].trim_end_matches(')')),
        None => (debug.as_str(), ""),
    };
    let mut snake = String::with_capacity(name.len() + 4);
    for (i, c) in name.chars().enumerate() {
        if c.is_ascii_uppercase() {
            if i > 0 {
                snake.push('_');
            }
            snake.push(c.to_ascii_lowercase());
        } else {
            snake.push(c);
        }
    }
    let args = args.replace('"', "").to_lowercase();
    if args.is_empty() {
        snake
    } else {
        format!("{snake} {args}")
    }
}
