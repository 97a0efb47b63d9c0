//! The rollout screen: starting an episode for the accepted plan, stepping and running it,
//! the switcher (force, hold, tau), saving the episode, loading a policy.

use sadp_core::{EpisodeMeta, FrameSource, Plan, RECORDER_VERSION};
use sadp_panes::rollout::{PolicyLine, RunMode, ScoreSample, SwitchControl};
use sadp_robot::{Recovery, SceneSpec};

use super::misrouted;
use crate::action::Action;
use crate::state::{AppState, Recording};
use crate::workers::robot::{RobotCmd, StepDrive};

/// How many steps the rollout pane's score chart keeps.
const P_HISTORY: usize = 512;

impl AppState {
    pub(super) fn update_rollout(&mut self, action: Action) -> Option<Action> {
        match action {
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
                let _ = self.estop();
                None
            }
            Action::Recover => {
                self.info("recover: clearing the stop or fault, nothing moves");
                self.robot(RobotCmd::Recover(Recovery::default()));
                None
            }
            Action::UnlockProtectiveStop => {
                self.info(
                    "recover and unlock: clearing the stop and unlocking a protective stop, \
                     nothing moves",
                );
                self.robot(RobotCmd::Recover(Recovery {
                    unlock_protective_stop: true,
                }));
                None
            }
            Action::ForceSwitch => {
                self.robot(RobotCmd::ForceSwitch);
                None
            }
            Action::ToggleHold => {
                let hold = self.ui.rollout.switch == SwitchControl::Auto;
                self.ui.rollout.switch = if hold {
                    SwitchControl::Hold
                } else {
                    SwitchControl::Auto
                };
                self.robot(RobotCmd::Hold(hold));
                None
            }
            Action::SetTau(t) => self.set_tau(t),
            Action::TauUp => self.set_tau(self.ui.rollout.tau + 0.05),
            Action::TauDown => self.set_tau(self.ui.rollout.tau - 0.05),
            Action::SaveEpisode => self.finish_episode(None),
            Action::SaveEpisodeFailed => self.finish_episode(Some(false)),
            Action::TakeOver => self.take_over(),
            Action::LoadPolicy(dir) => {
                // Like --policy: this bundle now serves every task.
                if let Some(source) = self.settings.policy.as_mut() {
                    source.explicit = Some(dir.clone().into());
                }
                self.ui.rollout.policy = PolicyLine::Loading;
                self.robot(RobotCmd::LoadPolicy(dir.into()));
                None
            }
            other => misrouted(&other),
        }
    }

    /// Asks the robot worker to choose and load the bundle of `task` (once per task; with
    /// `--policy` the bundle loaded at start-up serves every task, `--no-policy` loads none).
    pub(crate) fn choose_policy(&mut self, task: sadp_core::TaskId) {
        let Some(source) = self.settings.policy.clone() else {
            return;
        };
        if source.explicit.is_some() || self.policy_task == Some(task) {
            return;
        }
        self.policy_task = Some(task);
        self.ui.rollout.policy = PolicyLine::Loading;
        self.robot(RobotCmd::LoadPolicyFor { task, source });
    }

    /// The e-stop: the robot's stop handle first, from this thread (a stop does not wait for the
    /// worker's current call), then the worker ends the run and records the stop. The status
    /// line says stopped only when the controller confirmed it; false when it did not.
    pub(crate) fn estop(&mut self) -> bool {
        let direct = self.workers.stop.as_ref().map(|h| h.stop());
        self.robot(RobotCmd::Estop);
        self.ui.rollout.mode = RunMode::EStopped;
        match direct {
            Some(Ok(())) => self.warn("E-STOP: arm stopped; R recovers, then x resets"),
            Some(Err(e)) => {
                self.error(format!("E-STOP: {e}"));
                return false;
            }
            None => self.warn("E-STOP sent"),
        }
        true
    }

    /// Resets the robot for the accepted plan and starts recording an episode.
    pub(super) fn begin_episode(&mut self, teleop: bool) -> Option<Action> {
        let (Some(plan), Some(task)) = (self.accepted.clone(), self.task) else {
            self.warn("accept a plan first (Plan screen: p, then a)");
            return None;
        };
        let meta = EpisodeMeta {
            instruction: plan.instruction.clone(),
            plan: plan.clone(),
            robot_kind: self.ui.rollout.robot.clone(),
            // The robot worker names it (the robot's).
            points_source: None,
            scene: task.name().to_owned(),
            seed: self.seed,
            policy: None,
            recorder_version: RECORDER_VERSION.to_owned(),
            success: None,
            start_time: crate::time::rfc3339_now(),
        };
        let sink = crate::workers::sink::sink_factory(self.settings.data_dir.clone(), teleop);
        self.recording = Some(Recording {
            teleop,
            subgoals: Vec::new(),
            marks: Vec::new(),
            operator: false,
            takeovers: 0,
            plan: plan.clone(),
        });
        self.ui.rollout.operator_since = None;
        self.ui.teleop.takeover = false;
        self.ui.rollout.step = 0;
        self.ui.rollout.scores.clear();
        self.ui.rollout.last_action = None;
        self.ui.rollout.latency_ms = None;
        self.ui.rollout.judged = None;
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
            meta: Box::new(meta),
            sink: Some(sink),
        });
        None
    }

    fn steps(&mut self, n: u32, until_done: bool) -> Option<Action> {
        if self.accepted.is_none() {
            self.warn("accept a plan first (Plan screen: p, then a)");
            return None;
        }
        if self.recording.as_ref().is_some_and(|r| r.operator) {
            self.warn("the operator has the arm: hand it back first (o on the Teleop screen)");
            return None;
        }
        let continuous = n > 1 || until_done;
        if self.running() && continuous {
            self.info("already running; pause with space");
            return None;
        }
        if let Some(why) = &self.policy_error {
            self.error(format!("no policy to run: {why}"));
            return None;
        }
        if matches!(self.ui.rollout.policy, PolicyLine::Missing(_)) {
            self.warn(
                "no policy loaded: scripted step (robot holds its pose); use teleop (3) to move it",
            );
        }
        if continuous {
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

    /// Takeover: the operator drives the running policy episode from where the arm is (the
    /// worker ends a run in progress first); the screen changes when the worker confirms.
    fn take_over(&mut self) -> Option<Action> {
        match self.recording.as_ref() {
            None => self.warn("nothing to take over: accept a plan and run the policy first"),
            Some(r) if r.teleop => self.warn("a teleop demonstration is already the operator's"),
            Some(r) if r.operator => {
                self.info("the operator already has the arm (o on Teleop hands back)")
            }
            Some(_) => self.robot(RobotCmd::Operator(true)),
        }
        None
    }

    /// The worker's word on who drives the episode now.
    pub(super) fn on_control(&mut self, operator: bool, step: u32) {
        let Some(rec) = self.recording.as_mut() else {
            return;
        };
        rec.operator = operator;
        self.ui.teleop.takeover = operator;
        self.ui.teleop.recording = operator || rec.teleop;
        if operator {
            rec.takeovers += 1;
            self.ui.rollout.operator_since = Some(step);
            self.ui.teleop.marks = rec.marks.clone();
            self.ui.teleop.current = self
                .ui
                .rollout
                .active
                .as_ref()
                .map_or(self.ui.teleop.subgoals.len(), |(i, _)| *i);
            self.ui.screen = sadp_panes::Screen::Teleop;
            self.info(format!(
                "takeover after step {step}: the operator drives (jog, g, m marks the subgoal's \
                 end); o hands back, f saves"
            ));
        } else {
            self.ui.rollout.operator_since = None;
            self.ui.screen = sadp_panes::Screen::Rollout;
            self.info(format!(
                "handed back after step {step}: s / r runs the policy from the active subgoal"
            ));
        }
        self.refresh_help();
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

    /// Closes the episode being recorded (`success` None: unjudged).
    pub(super) fn finish_episode(&mut self, success: Option<bool>) -> Option<Action> {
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

    /// Shows one control step the robot worker ran.
    pub(super) fn on_step(&mut self, r: &crate::report::StepReport) {
        let ro = &mut self.ui.rollout;
        ro.step = r.step + 1;
        ro.scores.push(ScoreSample {
            p_t: r.p_t,
            subgoal: r.subgoal,
            switched: r.next_subgoal != Some(r.subgoal),
            operator: r.source == FrameSource::Teleop,
        });
        if ro.scores.len() > P_HISTORY {
            ro.scores.drain(..ro.scores.len() - P_HISTORY);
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

    /// Marks subgoal `index` of the accepted plan active (None: all done).
    pub(super) fn set_active(&mut self, index: Option<usize>) {
        let texts = self.accepted.as_ref().map(Plan::texts).unwrap_or_default();
        self.ui.rollout.active = index.and_then(|i| texts.get(i).map(|t| (i, t.clone())));
        self.ui.plan.active = self.ui.rollout.active.as_ref().map(|(i, _)| *i);
    }
}
