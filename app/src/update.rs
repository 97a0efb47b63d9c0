//! `AppState::update`: the one place state changes. Keyboard, gamepad, scripts and worker
//! reports all arrive here as [`Action`]s; side effects go to the workers as commands.

use anyhow::Result;

use sadp_core::{EpisodeMeta, FrameSource, Plan, RECORDER_VERSION, Subgoal, TaskId};
use sadp_panes::Screen;
use sadp_panes::rollout::{PolicyLine, RunMode, SwitchMode};
use sadp_robot::SceneSpec;

use crate::action::{Action, PolicyReport, ScreenName};
use crate::io_worker::IoCmd;
use crate::robot_worker::{Report, RobotCmd, StepDrive};
use crate::state::{AppState, InputTarget, Recording};
use crate::teleop::jog_twist;

/// How many p_t values the rollout pane keeps.
const P_HISTORY: usize = 512;

impl AppState {
    /// Applies one action; may return a follow-up action.
    pub(crate) fn update(&mut self, action: Action) -> Result<Option<Action>> {
        let follow = match action {
            Action::Quit => {
                self.quit = true;
                None
            }
            Action::Screen(s) => {
                self.ui.screen = screen_of(s);
                self.on_screen_change()
            }
            Action::NextScreen | Action::PrevScreen => {
                let all = Screen::ALL;
                let i = all.iter().position(|s| *s == self.ui.screen).unwrap_or(0);
                let n = all.len();
                let j = if action == Action::NextScreen {
                    (i + 1) % n
                } else {
                    (i + n - 1) % n
                };
                self.ui.screen = all[j];
                self.on_screen_change()
            }
            Action::Snapshot(name) => {
                self.snapshot = Some(name);
                None
            }
            Action::Dismiss => {
                self.ui.status.message = None;
                None
            }
            Action::EditTask => {
                self.ui.screen = Screen::Plan;
                self.input = Some(InputTarget::Task);
                self.ui.task.editing = true;
                None
            }
            Action::InputChar(c) => {
                if let Some(buf) = self.input_buffer() {
                    buf.push(c);
                }
                None
            }
            Action::InputBackspace => {
                if let Some(buf) = self.input_buffer() {
                    buf.pop();
                }
                None
            }
            Action::InputCancel => {
                if let Some(InputTarget::Reword(_)) = self.input {
                    self.ui.plan.editing = None;
                }
                self.end_input();
                None
            }
            Action::InputSubmit => self.submit_input(),
            Action::SetTask(text) => {
                self.ui.task.input = text;
                None
            }
            Action::Plan => self.request_plan(),
            Action::PlanUp => {
                self.ui.plan.selected = self.ui.plan.selected.saturating_sub(1);
                None
            }
            Action::PlanDown => {
                let n = self.ui.plan.rows.len();
                self.ui.plan.selected = (self.ui.plan.selected + 1).min(n.saturating_sub(1));
                None
            }
            Action::PlanEditSelected => {
                if let Some(row) = self.ui.plan.rows.get(self.ui.plan.selected) {
                    self.ui.plan.editing = Some(row.text.clone());
                    self.input = Some(InputTarget::Reword(self.ui.plan.selected));
                }
                None
            }
            Action::PlanInsertAfterSelected => {
                let at = self.ui.plan.selected + 2;
                self.edit_plan(|p| insert(p, at, "new subgoal"));
                self.ui.plan.selected = at - 1;
                Some(Action::PlanEditSelected)
            }
            Action::PlanDeleteSelected => {
                let i = self.ui.plan.selected + 1;
                self.edit_plan(|p| delete(p, i));
                None
            }
            Action::PlanMoveSelectedUp | Action::PlanMoveSelectedDown => {
                let i = self.ui.plan.selected + 1;
                let d = if action == Action::PlanMoveSelectedUp {
                    -1
                } else {
                    1
                };
                if self.edit_plan(|p| move_subgoal(p, i, d)) {
                    let n = self.ui.plan.rows.len();
                    self.ui.plan.selected = (i as i64 - 1 + d).clamp(0, n as i64 - 1) as usize;
                }
                None
            }
            Action::PlanReword(i, text) => {
                self.edit_plan(|p| reword(p, i, &text));
                None
            }
            Action::PlanInsert(i, text) => {
                self.edit_plan(|p| insert(p, i, &text));
                None
            }
            Action::PlanDelete(i) => {
                self.edit_plan(|p| delete(p, i));
                None
            }
            Action::PlanMove(i, d) => {
                self.edit_plan(|p| move_subgoal(p, i, d));
                None
            }
            Action::PlanAccept => self.accept_plan(),
            Action::Step(n) => self.steps(n, false),
            Action::StepOnce => self.steps(1, false),
            Action::Run => self.steps(self.settings.max_steps, true),
            Action::RunUntilDone(n) => self.steps(n, true),
            Action::Pause => {
                self.robot(RobotCmd::Pause);
                None
            }
            Action::Reset => {
                self.seed += 1;
                self.begin_episode(false)
            }
            Action::Estop => {
                self.robot(RobotCmd::Estop);
                self.ui.rollout.mode = RunMode::EStopped;
                self.warn("E-STOP sent");
                None
            }
            Action::ForceSwitch => {
                self.robot(RobotCmd::ForceSwitch);
                None
            }
            Action::ToggleHold => {
                let hold = self.ui.rollout.switch == SwitchMode::Auto;
                self.ui.rollout.switch = if hold {
                    SwitchMode::Hold
                } else {
                    SwitchMode::Auto
                };
                self.robot(RobotCmd::Hold(hold));
                None
            }
            Action::SetTau(t) => self.set_tau(t),
            Action::TauUp => self.set_tau(self.ui.rollout.tau + 0.05),
            Action::TauDown => self.set_tau(self.ui.rollout.tau - 0.05),
            Action::SaveEpisode => self.finish_episode(None),
            Action::SaveEpisodeFailed => self.finish_episode(Some(false)),
            Action::LoadPolicy(dir) => {
                self.ui.rollout.policy = PolicyLine::Loading;
                self.robot(RobotCmd::LoadPolicy(dir.into()));
                None
            }
            Action::TeleopStart => {
                self.ui.screen = Screen::Teleop;
                self.begin_episode(true)
            }
            Action::Twist(vx, vy, vz, wx, wy, wz) => {
                let t = [vx, vy, vz, wx, wy, wz];
                if t.iter().all(|v| v.is_finite()) {
                    self.stick_twist = t;
                    self.ui.teleop.twist = t;
                } else {
                    self.error("twist: every value must be finite");
                }
                None
            }
            Action::TeleopStep(n) => self.teleop_steps(n, self.stick_twist),
            Action::Jog(axis) => match jog_twist(&axis) {
                Some(t) => self.teleop_steps(1, t),
                None => {
                    self.error(format!(
                        "jog {axis:?}: expected x+, x-, y+, y-, z+, z-, yaw+ or yaw-"
                    ));
                    None
                }
            },
            Action::GripperToggle => {
                self.ui.teleop.gripper_open = !self.ui.teleop.gripper_open;
                self.teleop_steps(1, [0.0; 6])
            }
            Action::MarkSubgoalEnd => {
                if self.recording.is_none() {
                    self.error("not recording: start a demonstration first (t)");
                } else {
                    self.robot(RobotCmd::Mark);
                }
                None
            }
            Action::Unmark => {
                if let Some(r) = self.recording.as_mut() {
                    r.marks.pop();
                    self.ui.teleop.marks = r.marks.clone();
                    self.ui.teleop.current = r.marks.len();
                }
                None
            }
            Action::TeleopFinish => self.finish_episode(Some(true)),
            Action::RefreshEpisodes => {
                self.io(IoCmd::List);
                None
            }
            Action::EpisodeUp | Action::EpisodeDown => {
                let visible = self.ui.episodes.visible();
                let pos = visible.iter().position(|&i| i == self.ui.episodes.selected);
                let next = match (pos, action == Action::EpisodeUp) {
                    (Some(p), true) => p.saturating_sub(1),
                    (Some(p), false) => (p + 1).min(visible.len().saturating_sub(1)),
                    (None, _) => 0,
                };
                if let Some(&i) = visible.get(next) {
                    self.ui.episodes.selected = i;
                }
                None
            }
            Action::OpenEpisode(which) => {
                self.io(IoCmd::Open(which));
                None
            }
            Action::OpenSelected => match self.selected_episode() {
                Some(id) => Some(Action::OpenEpisode(id)),
                None => {
                    self.warn("no episode selected");
                    None
                }
            },
            Action::EditFilter => {
                self.input = Some(InputTarget::Filter);
                self.ui.episodes.filter_editing = true;
                None
            }
            Action::Filter(f) => {
                self.ui.episodes.filter = f;
                None
            }
            Action::EpisodeAccept | Action::EpisodeReject | Action::QueueEpisode => {
                let Some(id) = self.target_episode() else {
                    self.warn("no episode selected or open");
                    return Ok(None);
                };
                self.io(match action {
                    Action::EpisodeAccept => IoCmd::Review(id, true),
                    Action::EpisodeReject => IoCmd::Review(id, false),
                    _ => IoCmd::Queue(id),
                });
                None
            }
            Action::Cursor(d) => {
                self.with_editor(|e| {
                    e.move_cursor(d);
                    Ok(String::new())
                });
                None
            }
            Action::BoundaryNext | Action::BoundaryPrev => {
                let n = self.ui.annotation.segments.len();
                let b = self.ui.annotation.selected;
                self.ui.annotation.selected = if action == Action::BoundaryNext {
                    (b + 1).min(n.saturating_sub(2))
                } else {
                    b.saturating_sub(1)
                };
                self.sync_editor();
                None
            }
            Action::BoundaryMove(b, d) => {
                if b == 0 {
                    self.error("boundary_move: boundaries are numbered from 1");
                } else {
                    self.ui.annotation.selected = b - 1;
                    self.with_editor(|e| e.move_boundary_by(b - 1, d).map_err(Into::into));
                }
                None
            }
            Action::BoundaryNudge(d) => {
                let b = self.ui.annotation.selected;
                self.with_editor(|e| e.move_boundary_by(b, d).map_err(Into::into));
                None
            }
            Action::BoundaryToCursor => {
                let b = self.ui.annotation.selected;
                self.with_editor(|e| e.move_boundary_to_cursor(b).map_err(Into::into));
                None
            }
            Action::RenameSegment(i, text) => {
                if i == 0 {
                    self.error("rename_segment: segments are numbered from 1");
                } else {
                    self.with_editor(|e| {
                        e.apply(sadp_annotate::Edit::Rename {
                            segment: i - 1,
                            text: text.clone(),
                        })
                        .map_err(Into::into)
                    });
                }
                None
            }
            Action::Undo => {
                self.with_editor(|e| e.undo().map_err(Into::into));
                None
            }
            Action::Redo => {
                self.with_editor(|e| e.redo().map_err(Into::into));
                None
            }
            Action::LabelsSave => {
                match self
                    .editor
                    .as_ref()
                    .map(|(id, e)| (id.clone(), e.save_request()))
                {
                    Some((id, Some(req))) => self.io(IoCmd::SaveLabels(id, req.labels, req.reason)),
                    Some((_, None)) => self.info("labels unchanged; nothing to save"),
                    None => self.warn("no episode open"),
                }
                None
            }
            Action::Export => {
                self.io(IoCmd::Export);
                None
            }
            Action::Train => {
                self.io(IoCmd::Train);
                None
            }
            Action::BundleUp => {
                self.ui.queue.selected_bundle = self.ui.queue.selected_bundle.saturating_sub(1);
                None
            }
            Action::BundleDown => {
                let n = self.ui.queue.bundles.len();
                self.ui.queue.selected_bundle =
                    (self.ui.queue.selected_bundle + 1).min(n.saturating_sub(1));
                None
            }
            Action::DeploySelected => {
                match self.ui.queue.bundles.get(self.ui.queue.selected_bundle) {
                    Some(b) => {
                        let (id, path) = (b.id.clone(), b.path.clone());
                        self.io(IoCmd::Deploy(id));
                        Some(Action::LoadPolicy(path))
                    }
                    None => {
                        self.warn("no bundle to deploy");
                        None
                    }
                }
            }
            // ── worker reports ──
            Action::PlanReady(result) => {
                self.ui.task.planning = false;
                match result {
                    Ok(plan) => {
                        self.info(format!(
                            "plan with {} subgoals: review, edit, then accept (a)",
                            plan.subgoals.len()
                        ));
                        self.draft = Some(plan);
                        self.accepted = None;
                        self.ui.plan.selected = 0;
                        self.sync_plan();
                    }
                    Err(e) => self.error(format!("planner: {e}")),
                }
                None
            }
            Action::PolicyStatus(r) => {
                self.ui.rollout.policy = match r {
                    PolicyReport::Loaded(name, tau) => {
                        self.ui.rollout.tau = tau;
                        PolicyLine::Loaded(name)
                    }
                    PolicyReport::Missing(why) => PolicyLine::Missing(why),
                };
                None
            }
            Action::Stepped(r) => {
                self.on_step(&r);
                None
            }
            Action::RunStopped(reason) => {
                self.running = false;
                if self.ui.rollout.mode != RunMode::EStopped {
                    self.ui.rollout.mode =
                        if self.ui.rollout.active.is_none() && self.ui.rollout.n_subgoals > 0 {
                            RunMode::Done
                        } else {
                            RunMode::Paused
                        };
                }
                self.info(reason);
                None
            }
            Action::RobotReady(msg) => {
                self.ui.rollout.mode = RunMode::Idle;
                self.ui.rollout.robot = msg.split(' ').next().unwrap_or("").to_owned();
                self.info(msg);
                None
            }
            Action::Marked(frame, next) => {
                if let Some(r) = self.recording.as_mut() {
                    r.marks.push(frame);
                    self.ui.teleop.marks = r.marks.clone();
                }
                self.ui.teleop.current = next.unwrap_or(self.ui.teleop.subgoals.len());
                self.set_active(next);
                self.info(format!("subgoal end marked at frame {frame}"));
                None
            }
            Action::EpisodeClosed(path, frames, source) => {
                self.on_episode_closed(path, frames, source);
                None
            }
            Action::EpisodeSaved(id) => {
                self.info(format!("episode {id} saved to the store"));
                self.ui.rollout.recording = None;
                self.ui.teleop.recording = false;
                Some(Action::RefreshEpisodes)
            }
            Action::EpisodesListed(rows) => {
                self.ui.episodes.rows = rows;
                let n = self.ui.episodes.rows.len();
                self.ui.episodes.selected = self.ui.episodes.selected.min(n.saturating_sub(1));
                None
            }
            Action::EpisodeLoaded(ep) => {
                let editor = sadp_annotate::Editor::new(ep.labels.clone(), ep.scores.clone());
                self.editor = Some((ep.id.clone(), editor));
                self.ui.annotation.episode = format!("#{} {}", ep.id, ep.task);
                self.ui.annotation.revision = ep.revision.clone();
                self.ui.annotation.review = ep.review.clone();
                self.ui.annotation.selected = 0;
                self.sync_editor();
                self.ui.screen = Screen::Annotate;
                self.refresh_help();
                self.info(format!(
                    "opened episode {} ({} frames)",
                    ep.id,
                    ep.labels.n_frames()
                ));
                None
            }
            Action::QueueListed(rows, bundles) => {
                self.ui.queue.rows = rows;
                self.ui.queue.bundles = bundles;
                None
            }
            Action::JobProgress(label, ratio) => {
                self.ui.queue.job =
                    (ratio < 1.0).then(|| sadp_panes::queue::Progress { label, ratio });
                None
            }
            Action::LabelsSaved(rev) => {
                if let Some((_, editor)) = self.editor.as_mut() {
                    let labels = editor.labels().clone();
                    editor.mark_saved(&labels);
                }
                self.ui.annotation.revision = rev.clone();
                self.sync_editor();
                self.info(format!("labels saved as revision {rev}"));
                None
            }
            Action::Reviewed(id, state) => {
                if self.editor.as_ref().is_some_and(|(e, _)| *e == id) {
                    self.ui.annotation.review = state.clone();
                }
                self.info(format!("episode {id} {state}"));
                None
            }
            Action::Exported(dir) => {
                self.ui.queue.last_export = Some(dir.clone());
                self.ui.queue.job = None;
                self.info(format!("training set exported to {dir}"));
                None
            }
            Action::DeviceStatus(text) => {
                self.ui.teleop.device = text;
                None
            }
            Action::Notice(text) => {
                if !text.is_empty() {
                    self.info(text);
                }
                None
            }
            Action::WorkerError(text) => {
                self.running = false;
                self.error(text);
                None
            }
        };
        self.refresh_help();
        Ok(follow)
    }

    /// Handles a worker report; returns whether it answered a command.
    pub(crate) fn report(&mut self, report: Report) -> Result<()> {
        if report.done {
            self.pending = self.pending.saturating_sub(1);
        }
        let mut next = Some(report.action);
        while let Some(a) = next {
            next = self.update(a)?;
        }
        Ok(())
    }

    fn on_screen_change(&mut self) -> Option<Action> {
        match self.ui.screen {
            Screen::Episodes => Some(Action::RefreshEpisodes),
            Screen::Queue => {
                self.io(IoCmd::ListQueue);
                None
            }
            _ => None,
        }
    }

    fn input_buffer(&mut self) -> Option<&mut String> {
        match self.input? {
            InputTarget::Task => Some(&mut self.ui.task.input),
            InputTarget::Reword(_) => self.ui.plan.editing.as_mut(),
            InputTarget::Filter => Some(&mut self.ui.episodes.filter),
        }
    }

    fn end_input(&mut self) {
        self.input = None;
        self.ui.task.editing = false;
        self.ui.episodes.filter_editing = false;
    }

    fn submit_input(&mut self) -> Option<Action> {
        let target = self.input;
        self.end_input();
        match target? {
            InputTarget::Task => Some(Action::Plan),
            InputTarget::Reword(i) => {
                let text = self.ui.plan.editing.take().unwrap_or_default();
                Some(Action::PlanReword(i + 1, text))
            }
            InputTarget::Filter => None,
        }
    }

    fn request_plan(&mut self) -> Option<Action> {
        let instruction = self.ui.task.input.trim().to_owned();
        if instruction.is_empty() {
            self.warn("type an instruction first (i)");
            return None;
        }
        self.task = instruction.parse::<TaskId>().ok().or_else(|| {
            sadp_planner::BuiltinPlanner::new()
                .classify(&instruction)
                .ok()
        });
        self.ui.task.planning = true;
        self.info(format!("planning with {}…", self.workers.planner.name()));
        let planner = self.workers.planner.clone();
        let tx = self.workers.reports.clone();
        let objects: Vec<String> = self
            .task
            .map(|t| {
                sadp_planner::task_objects(t)
                    .iter()
                    .map(|s| (*s).to_owned())
                    .collect()
            })
            .unwrap_or_default();
        self.pending += 1;
        let spawned = std::thread::Builder::new()
            .name("sadp-planner".into())
            .spawn(move || {
                let result = planner
                    .plan(&instruction, &objects)
                    .map_err(|e| e.to_string());
                let _ = tx.send(Report {
                    action: Action::PlanReady(result),
                    done: true,
                });
            });
        if let Err(e) = spawned {
            self.pending -= 1;
            self.ui.task.planning = false;
            self.error(format!("cannot start the planner thread: {e}"));
        }
        None
    }

    /// Applies a plan edit to the draft; errors go to the status line. Returns success.
    fn edit_plan(&mut self, f: impl FnOnce(&Plan) -> Result<Plan, String>) -> bool {
        let Some(draft) = self.draft.as_ref() else {
            self.warn("no plan to edit: ask for a plan first (p)");
            return false;
        };
        match f(draft) {
            Ok(plan) => {
                self.draft = Some(plan);
                self.sync_plan();
                true
            }
            Err(e) => {
                self.error(e);
                false
            }
        }
    }

    fn accept_plan(&mut self) -> Option<Action> {
        let Some(plan) = self.draft.clone() else {
            self.warn("no plan to accept");
            return None;
        };
        if self.task.is_none() {
            self.error(format!(
                "cannot tell which simulator scene {:?} needs; use a known task",
                plan.instruction
            ));
            return None;
        }
        self.accepted = Some(plan);
        self.sync_plan();
        self.ui.screen = Screen::Rollout;
        self.begin_episode(false)
    }

    /// Resets the robot for the accepted plan and starts recording an episode.
    fn begin_episode(&mut self, teleop: bool) -> Option<Action> {
        let (Some(plan), Some(task)) = (self.accepted.clone(), self.task) else {
            self.warn("accept a plan first (Plan screen: p, then a)");
            return None;
        };
        let meta = EpisodeMeta {
            instruction: plan.instruction.clone(),
            plan: plan.clone(),
            robot_kind: self.ui.rollout.robot.clone(),
            scene: task.name().to_owned(),
            seed: self.seed,
            policy: None,
            recorder_version: RECORDER_VERSION.to_owned(),
            success: None,
            start_time: crate::time::rfc3339_now(),
        };
        let sink = crate::io_worker::sink_factory(self.settings.data_dir.clone(), teleop);
        self.recording = Some(Recording {
            teleop,
            subgoals: Vec::new(),
            marks: Vec::new(),
            plan: plan.clone(),
        });
        self.ui.rollout.step = 0;
        self.ui.rollout.p_history.clear();
        self.ui.rollout.last_action = None;
        self.ui.rollout.latency_ms = None;
        self.ui.rollout.recording = Some("episode (unsaved)".into());
        self.ui.teleop.recording = teleop;
        self.ui.teleop.marks.clear();
        self.ui.teleop.current = 0;
        self.ui.teleop.step = 0;
        self.set_active(Some(0));
        self.robot(RobotCmd::Begin {
            plan,
            scene: SceneSpec {
                task,
                seed: self.seed,
            },
            meta,
            sink: Some(sink),
        });
        None
    }

    fn steps(&mut self, n: u32, until_done: bool) -> Option<Action> {
        if self.accepted.is_none() {
            self.warn("accept a plan first (Plan screen: p, then a)");
            return None;
        }
        let continuous = n > 1 || until_done;
        if self.running && continuous {
            self.info("already running; pause with space");
            return None;
        }
        if matches!(
            self.ui.rollout.policy,
            PolicyLine::Missing(_) | PolicyLine::Loading
        ) {
            self.warn(
                "no policy loaded: scripted step (robot holds its pose); use teleop (3) to move it",
            );
        }
        if continuous {
            self.running = true;
            self.ui.rollout.mode = RunMode::Running;
        }
        self.robot(RobotCmd::Steps {
            n,
            drive: StepDrive::PolicyOrHold,
            until_done,
            paced: self.settings.paced && n > 1,
        });
        None
    }

    fn teleop_steps(&mut self, n: u32, twist: [f32; 6]) -> Option<Action> {
        if !self.recording.as_ref().is_some_and(|r| r.teleop) {
            self.warn("start a demonstration first (t)");
            return None;
        }
        self.ui.teleop.twist = twist;
        self.robot(RobotCmd::Steps {
            n,
            drive: StepDrive::Teleop {
                twist,
                gripper_open: self.ui.teleop.gripper_open,
            },
            until_done: false,
            paced: self.settings.paced && n > 1,
        });
        None
    }

    fn set_tau(&mut self, tau: f32) -> Option<Action> {
        let tau = if tau.is_finite() {
            tau.clamp(0.0, 1.0)
        } else {
            self.ui.rollout.tau
        };
        self.ui.rollout.tau = (tau * 100.0).round() / 100.0;
        self.robot(RobotCmd::Tau(self.ui.rollout.tau));
        None
    }

    fn finish_episode(&mut self, success: Option<bool>) -> Option<Action> {
        let Some(rec) = self.recording.as_ref() else {
            self.warn("nothing is being recorded");
            return None;
        };
        let source = if rec.teleop {
            FrameSource::Teleop
        } else {
            FrameSource::Policy
        };
        self.robot(RobotCmd::Finish { success, source });
        None
    }

    fn on_step(&mut self, r: &crate::report::StepReport) {
        let ro = &mut self.ui.rollout;
        ro.step = r.step + 1;
        if let Some(p) = r.p_t {
            ro.p_history.push(p);
            if ro.p_history.len() > P_HISTORY {
                ro.p_history.drain(..ro.p_history.len() - P_HISTORY);
            }
        }
        ro.last_action = Some(r.action);
        ro.latency_ms = Some(r.latency_ms);
        self.ui.teleop.step = r.step + 1;
        if let Some(rec) = self.recording.as_mut() {
            rec.subgoals.push(r.subgoal as u32);
        }
        if !r.clamped.is_empty() {
            self.warn(format!("action clamped: {}", r.clamped.join("; ")));
        }
        self.set_active(r.next_subgoal);
    }

    fn set_active(&mut self, index: Option<usize>) {
        let texts = self.accepted.as_ref().map(Plan::texts).unwrap_or_default();
        self.ui.rollout.active = index.and_then(|i| texts.get(i).map(|t| (i, t.clone())));
        self.ui.plan.active = self.ui.rollout.active.as_ref().map(|(i, _)| *i);
    }

    fn on_episode_closed(&mut self, path: std::path::PathBuf, frames: u32, source: FrameSource) {
        let Some(rec) = self.recording.take() else {
            self.error(format!(
                "episode {} closed, but no recording was known",
                path.display()
            ));
            return;
        };
        self.ui.rollout.recording = Some(format!(
            "{} (registering…)",
            path.file_name()
                .map(|f| f.to_string_lossy().into_owned())
                .unwrap_or_default()
        ));
        let labels = if rec.teleop {
            crate::labels::from_marks(&rec.plan, &rec.marks, frames)
        } else {
            crate::labels::from_subgoals(&rec.plan, &rec.subgoals)
        };
        match labels {
            Ok(labels) => {
                let reason = match source {
                    FrameSource::Teleop => "operator-marked subgoal ends (teleop)",
                    _ => "recorded subgoal switches",
                };
                self.io(IoCmd::Register {
                    path,
                    labels,
                    reason: reason.into(),
                });
            }
            Err(e) => {
                // The file is kept; register it without labels so nothing is lost.
                self.error(format!(
                    "episode {} saved, labels refused: {e:#}",
                    path.display()
                ));
                self.io(IoCmd::RegisterUnlabelled(path));
            }
        }
    }

    fn with_editor(&mut self, f: impl FnOnce(&mut sadp_annotate::Editor) -> Result<String>) {
        let Some((_, editor)) = self.editor.as_mut() else {
            self.warn("no episode open: open one from the episode list");
            return;
        };
        match f(editor) {
            Ok(msg) => {
                if !msg.is_empty() {
                    self.info(msg);
                }
            }
            Err(e) => self.error(format!("{e:#}")),
        }
        self.sync_editor();
    }

    pub(crate) fn sync_editor(&mut self) {
        let Some((_, editor)) = self.editor.as_ref() else {
            return;
        };
        let labels = editor.labels();
        let a = &mut self.ui.annotation;
        a.n_frames = labels.n_frames();
        a.segments = labels
            .segments()
            .iter()
            .map(|s| sadp_panes::annotation::SegmentRow {
                text: s.text.clone(),
                first: s.first,
                last: s.last,
            })
            .collect();
        a.cursor = editor.cursor();
        a.dirty = editor.is_dirty();
        a.selected = a.selected.min(a.segments.len().saturating_sub(2));
        let mut timeline = sadp_panes::timeline::TimelineState::new(
            a.episode.clone(),
            editor.clone(),
            self.ui.rollout.tau,
        );
        timeline.selected = a.selected;
        self.ui.timeline = Some(timeline);
    }

    fn selected_episode(&self) -> Option<String> {
        self.ui
            .episodes
            .rows
            .get(self.ui.episodes.selected)
            .map(|r| r.id.clone())
    }

    /// The episode an accept / reject / queue applies to: the open one on the annotation screen,
    /// else the selected one.
    fn target_episode(&self) -> Option<String> {
        if self.ui.screen == Screen::Annotate
            && let Some((id, _)) = &self.editor
        {
            return Some(id.clone());
        }
        self.selected_episode()
    }
}

fn screen_of(s: ScreenName) -> Screen {
    match s {
        ScreenName::Plan => Screen::Plan,
        ScreenName::Rollout => Screen::Rollout,
        ScreenName::Teleop => Screen::Teleop,
        ScreenName::Episodes => Screen::Episodes,
        ScreenName::Annotate => Screen::Annotate,
        ScreenName::Queue => Screen::Queue,
    }
}

fn rebuild(p: &Plan, subgoals: Vec<Subgoal>) -> Result<Plan, String> {
    Plan::new(p.instruction.clone(), p.objects.clone(), subgoals).map_err(|e| e.to_string())
}

fn index(p: &Plan, i: usize, what: &str) -> Result<usize, String> {
    if i == 0 || i > p.subgoals.len() {
        return Err(format!(
            "{what}: subgoal {i} does not exist (1..={})",
            p.subgoals.len()
        ));
    }
    Ok(i - 1)
}

fn reword(p: &Plan, i: usize, text: &str) -> Result<Plan, String> {
    let i = index(p, i, "plan_reword")?;
    let mut s = p.subgoals.clone();
    s[i].text = text.trim().to_owned();
    rebuild(p, s)
}

fn insert(p: &Plan, at: usize, text: &str) -> Result<Plan, String> {
    if at == 0 || at > p.subgoals.len() + 1 {
        return Err(format!(
            "plan_insert: position {at} is outside 1..={}",
            p.subgoals.len() + 1
        ));
    }
    let mut s = p.subgoals.clone();
    let template = s[at.saturating_sub(2).min(s.len() - 1)].clone();
    s.insert(
        at - 1,
        Subgoal {
            text: text.trim().to_owned(),
            ..template
        },
    );
    rebuild(p, s)
}

fn delete(p: &Plan, i: usize) -> Result<Plan, String> {
    let i = index(p, i, "plan_delete")?;
    if p.subgoals.len() == 1 {
        return Err("plan_delete: a plan needs at least one subgoal".into());
    }
    let mut s = p.subgoals.clone();
    s.remove(i);
    rebuild(p, s)
}

fn move_subgoal(p: &Plan, i: usize, d: i64) -> Result<Plan, String> {
    let from = index(p, i, "plan_move")?;
    let to = from as i64 + d;
    if to < 0 || to >= p.subgoals.len() as i64 {
        return Err(format!("plan_move: subgoal {i} cannot move by {d}"));
    }
    let mut s = p.subgoals.clone();
    let item = s.remove(from);
    s.insert(to as usize, item);
    rebuild(p, s)
}
