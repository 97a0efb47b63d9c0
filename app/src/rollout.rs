//! The one control step of DESIGN.md §3, shared by the TUI, headless scripts and `sadp-tui eval`.
//!
//! ```text
//! observe → history (N_OBS = 2) → policy.step → switcher (p_t < tau) → robot.apply(action[0])
//!         → Frame recorded (background writer) → logged to Rerun → StepReport shown
//! ```
//!
//! Public-in-crate API:
//! - [`Rollout::new`]`(robot, clock, rerun)` — owns a `Box<dyn Robot>`, the injected clock
//!   ([`Ticker`]: a stepped clock advanced by `dt` per step, or the wall clock) and a [`RerunLog`].
//! - [`Rollout::set_policy`]`(Option<PolicyRunner>)` — the loaded policy, or none (then only
//!   [`Drive::Manual`] steps run: teleop and scripted actions).
//! - [`Rollout::begin`]`(plan, scene, sink)` — resets the robot to `scene`, names the plan's objects
//!   as targets, starts recording into `sink` (any [`EpisodeSink`]; `None` records nothing).
//! - [`Rollout::step`]`(Drive)` → [`StepReport`] — one control step; [`Drive::Policy`] asks the
//!   policy, [`Drive::Manual`] applies a given action (teleop / script) with its frame source.
//! - [`Rollout::force_switch`] (the next step ends the subgoal), [`Rollout::set_hold`],
//!   [`Rollout::set_tau`] — operator overrides of the policy crate's `SubgoalSwitcher` (recorded
//!   as events); [`Rollout::mark_subgoal_end`] — teleop: the last frame ends the subgoal now.
//! - [`Rollout::estop`] — stops the robot now; [`Rollout::finish`]`(success)` — closes the episode
//!   file (success: the operator's, else the robot's judge's) and returns its path;
//!   [`Rollout::judge_task`] — the judge's verdict now; [`Rollout::is_done`],
//!   [`Rollout::step_count`], [`Rollout::tcp`].

use std::collections::VecDeque;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

use anyhow::{Context, Result, bail};

use sadp_core::{
    Action as RobotAction, Clock, Frame, FrameSource, Observation, Plan, Pose, SteppedClock,
};
use sadp_perception::PerceptionHandle;
use sadp_policy::{SubgoalSwitcher, SwitchEvent, SwitchMode};
use sadp_robot::{Robot, SceneSpec};

use crate::policy_runner::PolicyRunner;
use crate::recorder::{EpisodeSink, Recorder, StepData};
use crate::report::StepReport;
use crate::rerun_log::RerunLog;

/// Observations the policy sees (N_obs).
pub(crate) const N_OBS: usize = 2;
/// Default continuation threshold (paper: 0.2).
pub(crate) const DEFAULT_TAU: f32 = 0.2;

/// How time moves: headless runs step a [`SteppedClock`] by `dt` per control step (no sleeps);
/// the TUI reads the wall clock.
#[derive(Clone)]
pub(crate) enum Ticker {
    Stepped { clock: Arc<SteppedClock>, dt: f64 },
    Wall(Arc<dyn Clock>),
}

impl Ticker {
    fn now(&self) -> f64 {
        match self {
            Self::Stepped { clock, .. } => clock.now(),
            Self::Wall(clock) => clock.now(),
        }
    }

    fn tick(&self) {
        if let Self::Stepped { clock, dt } = self {
            clock.advance(*dt);
        }
    }
}

/// Who chooses the action of a step.
#[derive(Debug, Clone)]
pub(crate) enum Drive {
    /// The loaded policy (errors when none is loaded).
    Policy,
    /// A given action: teleop or a scripted executor.
    Manual {
        action: RobotAction,
        source: FrameSource,
    },
}

/// One rollout or demonstration in progress.
pub(crate) struct Rollout {
    robot: Box<dyn Robot>,
    policy: Option<PolicyRunner>,
    /// Why the last bundle could not be loaded: policy steps are refused, not run as holds.
    policy_error: Option<String>,
    ticker: Ticker,
    rerun: RerunLog,
    /// The camera pipeline the robot's target points come from, if any (logged to Rerun).
    perception: Option<PerceptionHandle>,
    history: VecDeque<Observation>,
    plan: Option<Plan>,
    switcher: SubgoalSwitcher,
    tau: f32,
    step: u32,
    recorder: Option<Recorder>,
    tcp: Option<Pose>,
    /// The operator has taken over this episode ([`Rollout::set_operator`]): policy steps are
    /// refused until they hand back.
    operator: bool,
}

impl Rollout {
    /// A rollout loop around `robot`; nothing runs until [`Rollout::begin`].
    pub(crate) fn new(robot: Box<dyn Robot>, ticker: Ticker, rerun: RerunLog) -> Self {
        Self {
            robot,
            policy: None,
            policy_error: None,
            ticker,
            rerun,
            perception: None,
            history: VecDeque::with_capacity(N_OBS),
            plan: None,
            switcher: SubgoalSwitcher::new(0, SwitchMode::Predicted { tau: DEFAULT_TAU }),
            tau: DEFAULT_TAU,
            step: 0,
            recorder: None,
            tcp: None,
            operator: false,
        }
    }

    /// Logs the operator view of `perception` (camera image, clusters, picks) with each step.
    pub(crate) fn with_perception(mut self, perception: Option<PerceptionHandle>) -> Self {
        self.perception = perception;
        self
    }

    /// The camera pipeline the robot's target points come from, if any.
    pub(crate) fn perception(&self) -> Option<&PerceptionHandle> {
        self.perception.as_ref()
    }

    /// Records an operator's action (a target pick) as an event of the open episode and in
    /// Rerun.
    pub(crate) fn operator_event(&self, text: &str) {
        self.event(text);
    }

    /// Installs (or removes) the policy used by [`Drive::Policy`]; its tau becomes the
    /// threshold. Returns a line describing it.
    pub(crate) fn set_policy(&mut self, policy: Option<PolicyRunner>) -> Option<String> {
        self.policy = policy;
        self.policy_error = None;
        let p = self.policy.as_ref()?;
        self.tau = p.tau();
        Some(p.describe())
    }

    /// A bundle failed to load (`why`): no policy, and policy steps are refused with `why`.
    pub(crate) fn set_policy_failed(&mut self, why: String) {
        self.policy = None;
        self.policy_error = Some(why);
    }

    /// Why the last bundle failed to load, if it did.
    pub(crate) fn policy_error(&self) -> Option<&str> {
        self.policy_error.as_deref()
    }

    /// Removes the policy (to install another and put this one back later).
    pub(crate) fn take_policy(&mut self) -> Option<PolicyRunner> {
        self.policy.take()
    }

    /// The loaded policy in one line (bundle id, variant, action kind, tau).
    pub(crate) fn describe_policy(&self) -> Option<String> {
        self.policy.as_ref().map(PolicyRunner::describe)
    }

    /// The folder of the loaded bundle.
    pub(crate) fn policy_dir(&self) -> Option<std::path::PathBuf> {
        self.policy.as_ref().map(PolicyRunner::bundle_dir)
    }

    /// The policy's bundle id and hash (episode metadata).
    pub(crate) fn policy_ref(&self) -> Option<sadp_core::PolicyRef> {
        self.policy.as_ref().map(PolicyRunner::policy_ref)
    }

    /// The switching threshold.
    pub(crate) fn tau(&self) -> f32 {
        self.tau
    }

    /// Whether a policy is loaded.
    pub(crate) fn has_policy(&self) -> bool {
        self.policy.is_some()
    }

    /// The robot kind (`sim`, `ur5e`, …).
    pub(crate) fn robot_kind(&self) -> String {
        self.robot.kind().to_owned()
    }

    /// Where the robot's target points come from (`truth`, `camera`, …; episodes record it).
    pub(crate) fn points_source(&self) -> String {
        self.robot.points_source().to_owned()
    }

    /// What the robot's gripper opening reports (bundles must have been trained on the same).
    pub(crate) fn gripper_feedback(&self) -> sadp_robot::GripperFeedback {
        self.robot.gripper_feedback()
    }

    /// Resets the robot to `scene`, targets the plan's objects and starts recording into `sink`.
    /// An episode still open is closed first (and its path returned).
    pub(crate) fn begin(
        &mut self,
        plan: Plan,
        scene: SceneSpec,
        sink: Option<Box<dyn EpisodeSink>>,
    ) -> Result<Option<PathBuf>> {
        // A bundle that refuses the plan's objects refuses before the robot is touched.
        let objects = match self.policy.as_ref() {
            Some(p) => p.target_objects(&plan)?,
            None => plan.objects.clone(),
        };
        let previous = self.finish(None)?.map(|(path, _)| path);
        self.robot.reset(scene).with_context(|| {
            format!("resetting the robot to {} seed {}", scene.task, scene.seed)
        })?;
        self.robot
            .set_target_objects(&objects)
            .context("naming the plan's objects as targets")?;
        let obs = self.robot.observe().context("first observation")?;
        obs.validate().context("first observation")?;
        if let Some(p) = self.policy.as_mut() {
            p.begin(&plan).context("starting the policy on the plan")?;
        }
        self.history.clear();
        self.tcp = Some(obs.proprio.tcp);
        self.history.push_back(obs);
        self.switcher = SubgoalSwitcher::new(plan.subgoals.len(), self.switch_mode());
        self.step = 0;
        self.operator = false;
        let t = self.ticker.now();
        self.rerun.new_episode(t)?;
        self.rerun.log_subgoal(0, t, 0, &plan.subgoals[0].text)?;
        self.plan = Some(plan);
        self.recorder = sink.map(Recorder::start).transpose()?;
        self.record_targets();
        Ok(previous)
    }

    /// Runs one control step.
    pub(crate) fn step(&mut self, drive: Drive) -> Result<StepReport> {
        let Some(plan) = self.plan.as_ref() else {
            bail!("no episode started: accept a plan (or start teleop) first");
        };
        let started = Instant::now();
        let mut obs = self.robot.observe().context("observing the robot")?;
        obs.validate().context("observation")?;
        // The scene as observed (before the action moves it), for the operator's 3D view.
        let scene = self
            .rerun
            .is_on()
            .then(|| self.robot.scene_view())
            .flatten();
        if obs.t == 0.0 {
            obs.t = self.ticker.now();
        }
        if self.history.len() == N_OBS {
            self.history.pop_front();
        }
        self.history.push_back(obs);
        let subgoal = self.switcher.active().min(plan.subgoals.len() - 1);
        let (action, p_t, source, mut clamped) = match drive {
            Drive::Policy if self.operator => {
                bail!("the operator has the arm: hand back to the policy first (o on Teleop)")
            }
            Drive::Policy => {
                let Some(policy) = self.policy.as_mut() else {
                    bail!("no policy loaded: use teleop (3) or scripted steps");
                };
                // Oldest first; the policy edge-pads a short history itself.
                let history = self.history.make_contiguous();
                let s = policy.infer(history, subgoal).context("policy step")?;
                (s.action, s.p_t, FrameSource::Policy, s.clamped)
            }
            Drive::Manual { action, source } => (action, None, source, Vec::new()),
        };
        let current = self
            .history
            .back()
            .cloned()
            .context("empty observation history")?;
        let step = self.step;
        let frame = Frame {
            step,
            t: current.t,
            proprio: current.proprio.to_vec(),
            action: action.to_array().map(|v| v as f32),
            subgoal_index: subgoal as u32,
            p_t,
            source,
        };
        frame.validate().context("recorded frame")?;
        // Switcher: p_t < tau (or an operator force) closes the subgoal on this frame.
        let switched = self.switcher.update(p_t, false);
        let report = self.robot.apply(&action).context("applying the action")?;
        let t = current.t;
        self.rerun.log_observation(step, &current, scene.as_ref())?;
        if let Some(view) = self.perception.as_ref().and_then(PerceptionHandle::view) {
            self.rerun.log_perception(step, t, &view)?;
        }
        self.rerun.log_scores(step, t, p_t, self.tau)?;
        if let Some(rec) = self.recorder.as_mut() {
            rec.step(StepData {
                frame: frame.clone(),
                obs: current,
            })?;
        }
        self.tcp = Some(action.tcp);
        self.step += 1;
        if let Some(ev) = switched {
            self.on_switch(&ev, "");
        }
        self.ticker.tick();
        Ok(StepReport {
            step,
            subgoal,
            next_subgoal: (!self.switcher.is_finished()).then_some(self.switcher.active()),
            p_t,
            action: frame.action,
            latency_ms: started.elapsed().as_secs_f64() * 1e3,
            source,
            clamped: {
                clamped.extend(report.clamped);
                clamped
            },
        })
    }

    fn switch_mode(&self) -> SwitchMode {
        match self.policy.as_ref() {
            Some(p) => p.switch_mode(self.tau),
            None => SwitchMode::Predicted { tau: self.tau },
        }
    }

    /// Logs a switcher event: a new phase band (or its end) in Rerun and an episode event.
    fn on_switch(&self, ev: &SwitchEvent, prefix: &str) {
        let t = self.ticker.now();
        let text = self
            .plan
            .as_ref()
            .and_then(|p| p.subgoals.get(self.switcher.active()));
        match ev {
            SwitchEvent::Finished { .. } => {
                let _ = self.rerun.log_subgoal_end(self.step, t, "done");
            }
            _ => {
                if let Some(sg) = text {
                    let _ = self
                        .rerun
                        .log_subgoal(self.step, t, self.switcher.active(), &sg.text);
                }
            }
        }
        self.event(&format!("{prefix}{} at step {}", ev.message(), self.step));
    }

    /// Records the camera targets in force (the picks and their clusters in the first
    /// observation's frame) as events at the start of the episode.
    fn record_targets(&self) {
        let Some(listing) = self.perception.as_ref().and_then(PerceptionHandle::listing) else {
            return;
        };
        for (object, cluster) in &listing.picks {
            match cluster.and_then(|i| listing.clusters.get(i)) {
                Some(c) => self.event(&format!("target {object:?}: cluster {c}")),
                None => self.event(&format!(
                    "target {object:?}: picked, but lost in this frame"
                )),
            }
        }
    }

    fn event(&self, text: &str) {
        let t = self.ticker.now();
        let _ = self.rerun.log_event(self.step, t, text);
        if let Some(rec) = &self.recorder {
            rec.event(t, text, false);
        }
    }

    /// Takeover (`operator` true): the operator drives this episode from where the arm is — no
    /// reset, the same file, the active subgoal kept — and policy steps are refused until they
    /// hand back (false). Each change is an episode event and a `control` band in Rerun; the
    /// frames record their source (`teleop` while the operator drives).
    pub(crate) fn set_operator(&mut self, operator: bool) -> Result<()> {
        if self.plan.is_none() {
            bail!("no episode to take over: accept a plan and start the policy first");
        }
        if self.operator == operator {
            return Ok(());
        }
        self.operator = operator;
        let (text, band) = if operator {
            (
                format!("operator takes over after step {}", self.step),
                "operator",
            )
        } else {
            let text = format!("operator hands back to the policy after step {}", self.step);
            (text, "policy")
        };
        self.event(&text);
        self.rerun.log_control(self.step, self.ticker.now(), band)?;
        Ok(())
    }

    /// Operator override: the next step ends the current subgoal (the switcher's force).
    pub(crate) fn force_switch(&mut self) {
        if self.plan.is_some() && !self.switcher.is_finished() {
            self.switcher.force_switch();
            self.event(&format!(
                "operator forces a switch after step {}",
                self.step
            ));
        }
    }

    /// Teleop: the last recorded frame ends the current subgoal (at once). Returns that frame.
    pub(crate) fn mark_subgoal_end(&mut self) -> Result<u32> {
        if self.step == 0 {
            bail!("no frame recorded yet: move the robot before marking a subgoal end");
        }
        if self.switcher.is_finished() {
            bail!("every subgoal already has its end marked");
        }
        let frame = self.step - 1;
        self.switcher.force_switch();
        if let Some(ev) = self.switcher.update(None, false) {
            self.on_switch(&ev, &format!("operator marked frame {frame}: "));
        }
        Ok(frame)
    }

    /// Operator override: hold the current subgoal whatever p_t says.
    pub(crate) fn set_hold(&mut self, hold: bool) {
        if let Some(ev) = self.switcher.set_hold(hold) {
            self.event(&ev.message());
        }
    }

    /// Sets the switching threshold (clamped to [0, 1]).
    pub(crate) fn set_tau(&mut self, tau: f32) -> f32 {
        self.tau = if tau.is_finite() {
            tau.clamp(0.0, 1.0)
        } else {
            self.tau
        };
        // The switcher's threshold is fixed at construction: rebuild it at the same subgoal.
        if let Some(plan) = self.plan.as_ref()
            && !self.switcher.is_finished()
        {
            let (active, held) = (self.switcher.active(), self.switcher.is_held());
            let mut s = SubgoalSwitcher::new(plan.subgoals.len(), self.switch_mode());
            for _ in 0..active {
                s.force_switch();
                let _ = s.update(None, false);
            }
            let _ = s.set_hold(held);
            self.switcher = s;
        }
        self.event(&format!("operator sets tau = {:.2}", self.tau));
        self.tau
    }

    /// Stops the robot now and records the e-stop.
    pub(crate) fn estop(&mut self) -> Result<()> {
        let result = self.robot.stop();
        self.event("E-STOP by operator");
        result.context("stopping the robot")
    }

    /// Clears a stop or fault as the operator confirmed (nothing moves); recorded as an event.
    pub(crate) fn recover(&mut self, recovery: sadp_robot::Recovery) -> Result<()> {
        self.robot
            .recover(recovery)
            .context("recovering the robot")?;
        self.event(if recovery.unlock_protective_stop {
            "operator recovers the robot (protective stop unlocked)"
        } else {
            "operator recovers the robot"
        });
        Ok(())
    }

    /// The robot's privileged scene geometry (`Robot::privileged_scene`; the simulator's), for
    /// the scripted operator; `None` on a real arm.
    pub(crate) fn privileged_scene(&self) -> Option<&dyn sadp_robot::DemoScene> {
        self.robot.privileged_scene()
    }

    /// The scenes the loaded bundle was trained on for `task` (its provenance), if it says.
    pub(crate) fn policy_trained_scenes(&self, task: sadp_core::TaskId) -> Option<Vec<(u64, u64)>> {
        self.policy
            .as_ref()
            .and_then(|p| p.trained_scenes(task).map(<[_]>::to_vec))
    }

    /// What the robot observes now, not recorded (the next step records its own observation).
    pub(crate) fn observe_now(&mut self) -> Result<sadp_core::Observation> {
        self.robot.observe().context("observing the robot")
    }

    /// The robot's judge (`Robot::success_judge`): the simulator's predicates, or sadp-ursim
    /// --scene's over its control channel; `None` where no judge sees the robot's scene.
    pub(crate) fn judge(&mut self) -> Option<&mut dyn sadp_robot::SuccessJudge> {
        self.robot.success_judge()
    }

    /// The robot's judge's verdict on the task now (the simulator's predicate): `None` without
    /// an episode, without a judge, or where the judge cannot tell.
    pub(crate) fn judge_task(&mut self) -> Result<Option<bool>> {
        if self.plan.is_none() {
            return Ok(None);
        }
        match self.robot.success_judge() {
            Some(judge) => judge.task_success().context("judging the task's success"),
            None => Ok(None),
        }
    }

    /// Closes the episode being recorded with `success`, or, when the operator gave none, the
    /// judge's verdict (recorded as an event); returns its path and the success it was closed
    /// with (None when nothing was recording).
    pub(crate) fn finish(
        &mut self,
        success: Option<bool>,
    ) -> Result<Option<(PathBuf, Option<bool>)>> {
        if self.recorder.is_none() {
            return Ok(None);
        }
        let success = match success {
            Some(s) => Some(s),
            None => {
                let judged = self.judge_task();
                self.event(&match &judged {
                    Ok(Some(true)) => "judged: task achieved".to_owned(),
                    Ok(Some(false)) => "judged: task not achieved".to_owned(),
                    Ok(None) => "not judged: no judge sees this robot's scene".to_owned(),
                    Err(e) => format!("not judged: {e:#}"),
                });
                judged.ok().flatten()
            }
        };
        let Some(rec) = self.recorder.take() else {
            return Ok(None);
        };
        self.rerun.flush();
        rec.finish(success).map(|path| Some((path, success)))
    }

    /// Frames recorded in this episode.
    pub(crate) fn step_count(&self) -> u32 {
        self.step
    }

    /// Whether the last subgoal has finished.
    pub(crate) fn is_done(&self) -> bool {
        self.switcher.is_finished()
    }

    /// The active subgoal index.
    pub(crate) fn subgoal(&self) -> usize {
        self.switcher.active()
    }

    /// The last commanded (or first observed) TCP pose.
    pub(crate) fn tcp(&self) -> Option<Pose> {
        self.tcp
    }
}
