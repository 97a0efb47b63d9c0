//! The workstation's state: what every pane shows plus the handles of the workers. Only
//! `update` and `on_event` (update/) change it; rendering reads `ui`.

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::mpsc::Sender;

use sadp_core::{Plan, TaskId};
use sadp_labels::Editor;
use sadp_panes::ScreenState;
use sadp_panes::status::Level;
use sadp_planner::Planner;
use sadp_robot::StopHandle;

use crate::keymap::Keymap;
use crate::policy_choice::PolicySource;
use crate::report::Report;
use crate::workers::io::IoCmd;
use crate::workers::robot::RobotCmd;

/// Where typed characters go.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum InputTarget {
    Task,
    Reword(usize),
    Filter,
}

/// The channels to the workers.
pub(crate) struct Workers {
    pub(crate) robot: Sender<RobotCmd>,
    pub(crate) io: Sender<IoCmd>,
    pub(crate) planner: Arc<dyn Planner>,
    /// Where spawned one-shot jobs (planning) report.
    pub(crate) reports: Sender<Report>,
    /// Stops the robot from this thread, without waiting for the robot worker (`None`: the
    /// robot's calls are short, its worker stops it between steps).
    pub(crate) stop: Option<Arc<dyn StopHandle>>,
}

/// Settings fixed at start-up.
#[derive(Debug, Clone)]
pub(crate) struct Settings {
    pub(crate) data_dir: PathBuf,
    /// Where the bundle of a task comes from; None with `--no-policy` (scripted holds).
    pub(crate) policy: Option<PolicySource>,
    pub(crate) seed: u64,
    /// Pace runs in real time (TUI) or as fast as possible (headless).
    pub(crate) paced: bool,
    pub(crate) max_steps: u32,
}

/// What is being recorded right now.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Recording {
    pub(crate) teleop: bool,
    /// Subgoal index of every recorded frame (to label policy rollouts).
    pub(crate) subgoals: Vec<u32>,
    /// Frames marked as subgoal ends (teleop).
    pub(crate) marks: Vec<u32>,
    /// The operator has taken over this policy episode (takeover: teleop drives it now).
    pub(crate) operator: bool,
    /// Takeovers so far in this episode.
    pub(crate) takeovers: u32,
    pub(crate) plan: Plan,
}

/// The whole app.
pub(crate) struct AppState {
    pub(crate) ui: ScreenState,
    pub(crate) keymap: Keymap,
    pub(crate) workers: Workers,
    pub(crate) settings: Settings,
    pub(crate) input: Option<InputTarget>,
    /// The plan being reviewed (unaccepted edits live here).
    pub(crate) draft: Option<Plan>,
    pub(crate) accepted: Option<Plan>,
    pub(crate) task: Option<TaskId>,
    /// The task whose bundle was last asked for (chosen once per task).
    pub(crate) policy_task: Option<TaskId>,
    /// Why the bundle could not be loaded: policy steps are refused with it.
    pub(crate) policy_error: Option<String>,
    pub(crate) seed: u64,
    pub(crate) recording: Option<Recording>,
    pub(crate) editor: Option<(String, Editor)>,
    /// Commands sent to workers and not yet answered (headless waits for zero).
    pub(crate) pending: u32,
    pub(crate) quit: bool,
    /// A snapshot the runner should write after the workers settle.
    pub(crate) snapshot: Option<String>,
    /// The camera pipeline's picks as last listed: object → its cluster (None: lost).
    pub(crate) picks: std::collections::BTreeMap<String, Option<usize>>,
    /// The twist held on the gamepad (or set by a script's `twist`).
    pub(crate) stick_twist: [f32; 6],
    /// A signal asked the app to exit (its name): it quits once every worker has answered.
    pub(crate) exit_on_idle: Option<String>,
    /// The terminal's columns and rows (headless: the snapshot size; `Action::Resize` sets it),
    /// for scrolling the log.
    pub(crate) screen_size: (u16, u16),
}

impl AppState {
    /// A fresh app on the given workers.
    pub(crate) fn new(keymap: Keymap, workers: Workers, settings: Settings) -> Self {
        let mut ui = ScreenState::default();
        ui.task.planner = workers.planner.name();
        ui.task.examples = TaskId::ALL
            .iter()
            .map(|t| t.instruction().to_owned())
            .collect();
        ui.rollout.tau = crate::rollout::DEFAULT_TAU;
        ui.rollout.max_steps = settings.max_steps;
        ui.teleop.device = "keyboard".into();
        ui.teleop.gripper_open = true;
        let seed = settings.seed;
        let mut app = Self {
            ui,
            keymap,
            workers,
            settings,
            input: None,
            draft: None,
            accepted: None,
            task: None,
            policy_task: None,
            policy_error: None,
            seed,
            recording: None,
            editor: None,
            pending: 0,
            quit: false,
            snapshot: None,
            picks: Default::default(),
            stick_twist: [0.0; 6],
            exit_on_idle: None,
            screen_size: (0, 0),
        };
        app.refresh_help();
        app
    }

    /// The keymap section that applies now: `text` while typing, `log` while the event log is
    /// open, else the screen's name.
    pub(crate) fn mode(&self) -> &'static str {
        if self.input.is_some() {
            return "text";
        }
        if self.ui.log_view.open {
            return "log";
        }
        crate::action::screen_name(self.ui.screen)
    }

    /// Whether a continuous run is in progress. The rollout pane's run mode is the one record of
    /// it: set to running when a run starts, changed when the robot worker reports it stopped.
    pub(crate) fn running(&self) -> bool {
        self.ui.rollout.mode == sadp_panes::rollout::RunMode::Running
    }

    /// Regenerates the help line from the keymap.
    pub(crate) fn refresh_help(&mut self) {
        self.ui.status.help = self.keymap.help(self.mode());
    }

    pub(crate) fn info(&mut self, text: impl Into<String>) {
        self.message(Level::Info, text.into());
    }

    pub(crate) fn warn(&mut self, text: impl Into<String>) {
        self.message(Level::Warn, text.into());
    }

    pub(crate) fn error(&mut self, text: impl Into<String>) {
        self.message(Level::Error, text.into());
    }

    /// Shows a message on the status line and keeps it, whole, in the event log (headless
    /// prints each entry of the log, the TUI writes each to its log file).
    fn message(&mut self, level: Level, text: String) {
        self.ui.status.message = Some((level, text.clone()));
        self.log_only(level, text);
    }

    /// Keeps a message in the event log only: the status line goes on showing what it shows
    /// (an e-stop's confirmation must not give way to the stopped run's own report).
    pub(crate) fn log_only(&mut self, level: Level, text: impl Into<String>) {
        self.ui
            .log
            .push(crate::time::time_of_day_now(), level, text.into());
        self.refresh_log_hint();
    }

    /// The status line's hint that the event log holds more than the message it shows.
    pub(crate) fn refresh_log_hint(&mut self) {
        let log = &self.ui.log;
        let more = (log.len() as u64 + log.dropped()).saturating_sub(1);
        self.ui.status.log_hint = if more == 0 || self.ui.log_view.open {
            String::new()
        } else {
            let key = self
                .keymap
                .key_for("global", &crate::action::Action::ToggleLog)
                .unwrap_or_else(|| "toggle_log".into());
            match log.errors() {
                0 => format!("{key} log: {more} more"),
                n => format!("{key} log: {more} more, {n} error(s)"),
            }
        };
    }

    /// Sends a command to the robot worker (counted until answered).
    pub(crate) fn robot(&mut self, cmd: RobotCmd) {
        if self.workers.robot.send(cmd).is_ok() {
            self.pending += 1;
        } else {
            self.error(
                "the robot worker has stopped; restart sadp-tui (recorded files are closed)",
            );
        }
    }

    /// Sends a command to the file / store worker (counted until answered).
    pub(crate) fn io(&mut self, cmd: IoCmd) {
        if self.workers.io.send(cmd).is_ok() {
            self.pending += 1;
        } else {
            self.error("the store worker has stopped; restart sadp-tui");
        }
    }

    /// Mirrors the draft plan into the plan pane.
    pub(crate) fn sync_plan(&mut self) {
        let plan = self.draft.as_ref();
        self.ui.plan.instruction = plan.map(|p| p.instruction.clone()).unwrap_or_default();
        self.ui.plan.rows = plan
            .map(|p| {
                p.subgoals
                    .iter()
                    .map(|s| sadp_panes::plan::PlanRow {
                        text: s.text.clone(),
                        primitive: s.primitive.name().to_owned(),
                        target: s.target.clone(),
                    })
                    .collect()
            })
            .unwrap_or_default();
        let n = self.ui.plan.rows.len();
        self.ui.plan.selected = self.ui.plan.selected.min(n.saturating_sub(1));
        self.ui.plan.accepted = self.accepted.is_some() && self.accepted == self.draft;
        let subgoals = self.accepted.as_ref().map(Plan::texts).unwrap_or_default();
        self.ui.rollout.n_subgoals = subgoals.len();
        self.ui.teleop.subgoals = subgoals;
        self.sync_targets();
    }
}
