//! The one `Action` enum: everything the operator can do in the workstation — a key press, a
//! gamepad button, a headless script line — is an `Action` handled by `AppState::update`, which
//! routes it to its screen's handler by [`Action::scope`]. What workers report is a separate
//! type (`crate::report::Event`).
//!
//! Actions deserialize from snake_case (keymap TOML values and script lines); `InputChar` is
//! `#[serde(skip)]` (typed characters come from the terminal, not from a keymap).

use serde::{Deserialize, Deserializer};

use sadp_panes::Screen;

/// Which part of the app handles an action.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Scope {
    /// Quit, screen switching, snapshots, the status line, opening the event log.
    Global,
    /// Scrolling and filtering the open event log.
    Log,
    /// Text input (instruction, reword, filter).
    Input,
    Plan,
    Rollout,
    Teleop,
    Episodes,
    Annotate,
    Queue,
    Perception,
}

/// The script / keymap name of a screen (`screen rollout`).
pub(crate) fn screen_name(screen: Screen) -> &'static str {
    match screen {
        Screen::Plan => "plan",
        Screen::Rollout => "rollout",
        Screen::Teleop => "teleop",
        Screen::Episodes => "episodes",
        Screen::Annotate => "annotate",
        Screen::Queue => "queue",
        Screen::Perception => "perception",
    }
}

/// Deserializes a [`Screen`] from its snake_case name.
fn screen_by_name<'de, D: Deserializer<'de>>(d: D) -> Result<Screen, D::Error> {
    const NAMES: &[&str] = &[
        "plan",
        "rollout",
        "teleop",
        "episodes",
        "annotate",
        "queue",
        "perception",
    ];
    let name = String::deserialize(d)?;
    Screen::ALL
        .into_iter()
        .find(|s| screen_name(*s) == name)
        .ok_or_else(|| serde::de::Error::unknown_variant(&name, NAMES))
}

/// Everything that can happen in the workstation. Indices in scripts are 1-based, as on screen.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub(crate) enum Action {
    // ── global ──
    Quit,
    Screen(#[serde(deserialize_with = "screen_by_name")] Screen),
    NextScreen,
    PrevScreen,
    /// Headless: write the screen as text to `<snapshots>/<name>.txt`.
    Snapshot(String),
    /// Clears the status message (the event log keeps it).
    Dismiss,
    /// Opens the event log over the current screen, or closes it.
    ToggleLog,
    /// The terminal's size changed (columns, rows): the event log scrolls within it.
    #[serde(skip)]
    Resize(u16, u16),

    // ── the event log (open over any screen) ──
    CloseLog,
    /// Scrolls one message older / newer.
    LogUp,
    LogDown,
    /// Scrolls a page of messages older / newer.
    LogPageUp,
    LogPageDown,
    /// The oldest / the newest message.
    LogHome,
    LogEnd,
    /// Shows only the errors, or everything again.
    LogErrorsOnly,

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
    /// Stops the arm now: the UI thread calls the robot's stop handle itself (it does not wait
    /// for the robot worker's current call), then the worker records the stop.
    Estop,
    /// Clears a stop or a fault without moving the arm (a protective stop stays locked).
    Recover,
    /// Recovers and unlocks a protective stop: the operator has inspected its cause.
    UnlockProtectiveStop,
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
    /// Takeover, on the Rollout screen: pauses the policy and hands the arm to teleop from where
    /// it is — no reset, the same episode, the active subgoal kept (`m` marks its end).
    TakeOver,
    /// Hands a taken-over episode back to the policy (it resumes at the active subgoal on the
    /// next step or run).
    HandBack,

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
    /// `episode_success false`: the operator's verdict on the open (or selected) episode's
    /// success, over the judge's (the store's record; the file keeps what it recorded).
    EpisodeSuccess(bool),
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

    // ── perception (camera targets) ──
    /// Captures a fresh camera frame and lists its clusters.
    CaptureClusters,
    ClusterUp,
    ClusterDown,
    /// Selects the next / previous target object of the plan.
    TargetNext,
    TargetPrev,
    /// Picks the selected cluster for the selected object.
    PickSelected,
    /// `pick rubbish 0`: cluster 0 of the latest listing shows the rubbish (numbers as listed,
    /// `#0` first, like `SADP_UR_PICK`).
    Pick(String, usize),
    /// Forgets every pick.
    ClearPicks,
}

impl Action {
    /// The handler of this action (an exhaustive match: a new action must be routed).
    pub(crate) fn scope(&self) -> Scope {
        use Action as A;
        match self {
            A::Quit
            | A::Screen(_)
            | A::NextScreen
            | A::PrevScreen
            | A::Snapshot(_)
            | A::Dismiss
            | A::ToggleLog
            | A::Resize(..) => Scope::Global,
            A::CloseLog
            | A::LogUp
            | A::LogDown
            | A::LogPageUp
            | A::LogPageDown
            | A::LogHome
            | A::LogEnd
            | A::LogErrorsOnly => Scope::Log,
            A::InputSubmit | A::InputCancel | A::InputBackspace | A::InputChar(_) => Scope::Input,
            A::EditTask
            | A::SetTask(_)
            | A::Plan
            | A::PlanUp
            | A::PlanDown
            | A::PlanEditSelected
            | A::PlanInsertAfterSelected
            | A::PlanDeleteSelected
            | A::PlanMoveSelectedUp
            | A::PlanMoveSelectedDown
            | A::PlanReword(..)
            | A::PlanInsert(..)
            | A::PlanDelete(_)
            | A::PlanMove(..)
            | A::PlanAccept => Scope::Plan,
            A::Step(_)
            | A::StepOnce
            | A::Run
            | A::Pause
            | A::RunUntilDone(_)
            | A::Reset
            | A::Estop
            | A::Recover
            | A::UnlockProtectiveStop
            | A::ForceSwitch
            | A::ToggleHold
            | A::SetTau(_)
            | A::TauUp
            | A::TauDown
            | A::SaveEpisode
            | A::SaveEpisodeFailed
            | A::LoadPolicy(_)
            | A::TakeOver => Scope::Rollout,
            A::TeleopStart
            | A::Twist(..)
            | A::TeleopStep(_)
            | A::Jog(_)
            | A::GripperToggle
            | A::MarkSubgoalEnd
            | A::Unmark
            | A::TeleopFinish
            | A::HandBack => Scope::Teleop,
            A::RefreshEpisodes
            | A::EpisodeUp
            | A::EpisodeDown
            | A::OpenEpisode(_)
            | A::OpenSelected
            | A::EditFilter
            | A::Filter(_)
            | A::EpisodeAccept
            | A::EpisodeReject
            | A::EpisodeSuccess(_)
            | A::QueueEpisode => Scope::Episodes,
            A::Cursor(_)
            | A::BoundaryNext
            | A::BoundaryPrev
            | A::BoundaryMove(..)
            | A::BoundaryNudge(_)
            | A::BoundaryToCursor
            | A::RenameSegment(..)
            | A::Undo
            | A::Redo
            | A::LabelsSave => Scope::Annotate,
            A::Export | A::Train | A::BundleUp | A::BundleDown | A::DeploySelected => Scope::Queue,
            A::CaptureClusters
            | A::ClusterUp
            | A::ClusterDown
            | A::TargetNext
            | A::TargetPrev
            | A::PickSelected
            | A::Pick(..)
            | A::ClearPicks => Scope::Perception,
        }
    }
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
