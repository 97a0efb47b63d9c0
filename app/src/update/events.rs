//! Worker reports: what the robot, store, planner and gamepad workers tell the app. Kept apart
//! from user actions; a report may lead to a follow-up action (e.g. refresh the episode list).

use sadp_core::FrameSource;
use sadp_panes::Screen;
use sadp_panes::rollout::{PolicyLine, RunMode};
use sadp_panes::status::Level;

use crate::action::Action;
use crate::report::{Event, PolicyReport};
use crate::rows;
use crate::state::AppState;
use crate::workers::io::IoCmd;

impl AppState {
    /// Applies one worker event; may return a follow-up action.
    pub(crate) fn on_event(&mut self, event: Event) -> Option<Action> {
        match event {
            Event::Input(action) => return Some(action),
            Event::PlanReady(result) => {
                self.ui.task.planning = false;
                match result {
                    Ok(plan) => {
                        self.info(format!(
                            "plan with {} subgoals: review, edit, then accept (a)",
                            plan.subgoals.len()
                        ));
                        self.draft = Some(plan);
                        self.accepted = None;
                        // The task is known: its bundle loads while the plan is reviewed.
                        if let Some(task) = self.task {
                            self.choose_policy(task);
                        }
                        self.ui.plan.selected = 0;
                        self.sync_plan();
                    }
                    Err(e) => self.error(format!("planner: {e}")),
                }
            }
            Event::PolicyStatus(r) => match r {
                PolicyReport::Loaded { line, tau, note } => {
                    self.ui.rollout.tau = tau;
                    self.policy_error = None;
                    match note {
                        Some(note) => self.warn(note),
                        None => self.info(format!("policy loaded: {line}")),
                    }
                    self.ui.rollout.policy = PolicyLine::Loaded(line);
                }
                // A bundle that cannot load is an error on the status line (a headless run
                // exits non-zero with it), and the rollout pane says why nothing runs.
                PolicyReport::Failed(why) => {
                    self.ui.rollout.policy = PolicyLine::Missing(why.clone());
                    self.error(why.clone());
                    self.policy_error = Some(why);
                }
            },
            Event::Stepped(r) => {
                self.on_step(&r);
                self.follow_perception();
            }
            Event::Perception(report) => self.on_perception(report),
            Event::RunStopped(reason) if self.ui.rollout.mode == RunMode::EStopped => {
                // The status line keeps the e-stop's confirmation (or its failure).
                self.log_only(Level::Info, format!("run ended: {reason}"));
            }
            Event::RunStopped(reason) => {
                self.ui.rollout.mode =
                    if self.ui.rollout.active.is_none() && self.ui.rollout.n_subgoals > 0 {
                        RunMode::Done
                    } else {
                        RunMode::Paused
                    };
                match self.ui.rollout.judged {
                    Some(achieved) if self.ui.rollout.mode == RunMode::Done => self.info(format!(
                        "{reason}; judged: task {}",
                        if achieved { "achieved" } else { "NOT achieved" }
                    )),
                    _ => self.info(reason),
                }
            }
            Event::Recovered(msg) => {
                if self.ui.rollout.mode == RunMode::EStopped {
                    self.ui.rollout.mode = RunMode::Paused;
                }
                self.info(msg);
            }
            Event::RobotReady(msg) => {
                self.ui.rollout.mode = RunMode::Idle;
                self.ui.rollout.robot = msg.split(' ').next().unwrap_or("").to_owned();
                self.info(msg);
            }
            Event::Marked(frame, next) => {
                if let Some(r) = self.recording.as_mut() {
                    r.marks.push(frame);
                    self.ui.teleop.marks = r.marks.clone();
                }
                self.ui.teleop.current = next.unwrap_or(self.ui.teleop.subgoals.len());
                self.set_active(next);
                self.info(format!("subgoal end marked at frame {frame}"));
            }
            Event::Control { operator, step } => self.on_control(operator, step),
            Event::Judged(achieved) => self.ui.rollout.judged = Some(achieved),
            Event::EpisodeClosed {
                path,
                frames,
                source,
                success,
            } => {
                if let Some(s) = success {
                    self.info(format!(
                        "episode recorded as a {}",
                        if s { "success" } else { "failure" }
                    ));
                }
                self.on_episode_closed(path, frames, source);
                // A takeover ends with its episode.
                self.ui.teleop.takeover = false;
                self.ui.rollout.operator_since = None;
            }
            Event::EpisodeSaved(id) => {
                self.info(format!("episode {id} saved to the store"));
                self.ui.rollout.recording = None;
                self.ui.teleop.recording = false;
                return Some(Action::RefreshEpisodes);
            }
            Event::EpisodesListed(listing) => {
                self.ui.episodes.rows = rows::episode_rows(&listing);
                let n = self.ui.episodes.rows.len();
                self.ui.episodes.selected = self.ui.episodes.selected.min(n.saturating_sub(1));
            }
            Event::EpisodeLoaded(ep) => {
                let editor = sadp_labels::Editor::new(ep.labels.clone(), ep.scores.clone());
                self.editor = Some((ep.id.clone(), editor));
                self.ui.annotation.episode = format!("#{} {}", ep.id, ep.task);
                self.ui.annotation.revision = ep.revision.clone();
                self.ui.annotation.review = ep.review.clone();
                self.ui.annotation.operator = ep.operator.clone();
                self.ui.annotation.selected = 0;
                self.sync_editor();
                self.ui.screen = Screen::Annotate;
                self.refresh_help();
                self.info(format!(
                    "opened episode {} ({} frames)",
                    ep.id,
                    ep.labels.n_frames()
                ));
            }
            Event::QueueListed(listing) => {
                self.ui.queue.rows = rows::queue_rows(&listing);
                self.ui.queue.bundles = rows::bundle_rows(&listing);
            }
            Event::JobProgress(label, ratio) => {
                self.ui.queue.job =
                    (ratio < 1.0).then_some(sadp_panes::queue::Progress { label, ratio });
            }
            Event::LabelsSaved(rev) => {
                if let Some((_, editor)) = self.editor.as_mut() {
                    let labels = editor.labels().clone();
                    editor.mark_saved(&labels);
                }
                self.ui.annotation.revision = rev.clone();
                self.sync_editor();
                self.info(format!("labels saved as revision {rev}"));
            }
            Event::Reviewed(id, state) => {
                if self.editor.as_ref().is_some_and(|(e, _)| *e == id) {
                    self.ui.annotation.review = state.clone();
                }
                self.info(format!("episode {id} {state}"));
            }
            Event::Exported(dir) => {
                self.ui.queue.last_export = Some(dir.clone());
                self.ui.queue.job = None;
                self.info(format!("training set exported to {dir}"));
            }
            Event::DeviceStatus(text) => self.ui.teleop.device = text,
            Event::Notice(text) => {
                if !text.is_empty() {
                    self.info(text);
                }
            }
            // A run that an error stops also reports `RunStopped`, which ends the run mode.
            Event::WorkerError(text) => self.error(text),
            Event::Signal(name) => self.on_signal(name),
        }
        None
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
                    _ if rec.takeovers > 0 => {
                        "recorded subgoal switches, operator-marked ends while taken over"
                    }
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
}
