//! The robot worker: a thread that owns the [`Rollout`] (robot, policy, recorder, Rerun log) and
//! runs control steps on request, so inference and robot I/O never block the UI. Every command
//! gets exactly one final report (`done = true`); a run also reports each step on the way.

use std::path::{Path, PathBuf};
use std::sync::mpsc::{Receiver, Sender, TryRecvError};
use std::time::{Duration, Instant};

use sadp_core::{EpisodeMeta, FrameSource, Plan, TaskId};
use sadp_robot::{Recovery, RobotError, SceneSpec};

use super::perception::PerceptionCmd;
use super::sink::SinkFactory;
use crate::policy_choice::PolicySource;
use crate::report::{Event, PolicyReport, Report};
use crate::rollout::{Drive, Rollout};
use crate::teleop::twist_action;

/// Who drives a run of steps.
#[derive(Debug, Clone)]
pub(crate) enum StepDrive {
    /// The policy when loaded; otherwise the robot holds its pose (a scripted no-op step).
    PolicyOrHold,
    /// A teleop twist and gripper command.
    Teleop { twist: [f32; 6], gripper_open: bool },
}

/// What the app asks the robot worker to do.
pub(crate) enum RobotCmd {
    /// Resets the scene for `plan` and starts recording (`sink` None records nothing).
    Begin {
        plan: Plan,
        scene: SceneSpec,
        /// Boxed: the episode's metadata is most of the command's size.
        meta: Box<EpisodeMeta>,
        sink: Option<SinkFactory>,
    },
    /// Runs up to `n` steps; `until_done` stops after the last subgoal; `paced` keeps real time.
    Steps {
        n: u32,
        drive: StepDrive,
        until_done: bool,
        paced: bool,
    },
    Pause,
    Estop,
    /// Clears a stop or fault as the operator confirmed (nothing moves).
    Recover(Recovery),
    ForceSwitch,
    Hold(bool),
    Tau(f32),
    Mark,
    /// Takeover: the operator drives the episode from where the arm is (true) / hands back to
    /// the policy (false). A run in progress ends first (it is interrupted, like a reset).
    Operator(bool),
    /// Closes the episode (`success`) and reports the file.
    Finish {
        success: Option<bool>,
        source: FrameSource,
    },
    /// Loads the bundle in this folder (`--policy`, a script's `load_policy`, a deploy).
    LoadPolicy(PathBuf),
    /// Chooses the bundle of `task` (`crate::policy_choice::choose`) and loads it unless it is
    /// the one loaded.
    LoadPolicyFor {
        task: TaskId,
        source: PolicySource,
    },
    /// A command for the camera pipeline (handled between the steps of a run).
    Perception(PerceptionCmd),
}

/// Control period of the simulator and the UR5e loop (10 Hz).
pub(crate) const DT: f64 = 0.1;

/// Runs the worker until the command channel closes.
pub(crate) fn run(mut rollout: Rollout, rx: Receiver<RobotCmd>, tx: Sender<Report>) {
    let send = |event: Event, done: bool| {
        let _ = tx.send(Report { event, done });
    };
    let mut deferred: Vec<RobotCmd> = Vec::new();
    loop {
        let cmd = if deferred.is_empty() {
            match rx.recv() {
                Ok(c) => c,
                Err(_) => break,
            }
        } else {
            deferred.remove(0)
        };
        match cmd {
            RobotCmd::Steps {
                n,
                drive,
                until_done,
                paced,
            } => {
                let reason = run_steps(
                    &mut rollout,
                    &rx,
                    &tx,
                    &mut deferred,
                    n,
                    &drive,
                    until_done,
                    paced,
                );
                // The run ended: what the robot's judge (the simulator) says of the task now. A
                // judge that cannot answer (a lost controller, already reported by the run) says
                // nothing here; saving records why it was not judged.
                if let Ok(Some(achieved)) = rollout.judge_task() {
                    send(Event::Judged(achieved), false);
                }
                send(Event::RunStopped(reason), true);
            }
            other => handle(&mut rollout, other, &send),
        }
    }
    // The app is gone: close any open recording so nothing recorded is lost.
    let _ = rollout.finish(None);
}

#[allow(clippy::too_many_arguments)]
fn run_steps(
    rollout: &mut Rollout,
    rx: &Receiver<RobotCmd>,
    tx: &Sender<Report>,
    deferred: &mut Vec<RobotCmd>,
    n: u32,
    drive: &StepDrive,
    until_done: bool,
    paced: bool,
) -> String {
    let send = |event: Event, done: bool| {
        let _ = tx.send(Report { event, done });
    };
    for i in 0..n {
        // Operator commands between steps: pause / e-stop end the run at once.
        loop {
            match rx.try_recv() {
                Ok(RobotCmd::Pause) => {
                    send(Event::Notice("paused".into()), true);
                    return format!("paused after {i} steps");
                }
                Ok(RobotCmd::Estop) => {
                    handle(rollout, RobotCmd::Estop, &send);
                    return "e-stop".into();
                }
                Ok(
                    c @ (RobotCmd::ForceSwitch
                    | RobotCmd::Hold(_)
                    | RobotCmd::Tau(_)
                    | RobotCmd::Mark
                    | RobotCmd::Perception(_)),
                ) => {
                    handle(rollout, c, &send);
                }
                Ok(more @ RobotCmd::Steps { .. }) => deferred.push(more),
                Ok(other) => {
                    deferred.push(other);
                    return format!("interrupted after {i} steps");
                }
                Err(TryRecvError::Empty) => break,
                Err(TryRecvError::Disconnected) => return "app closed".into(),
            }
        }
        let started = Instant::now();
        let d = match drive {
            StepDrive::PolicyOrHold if rollout.has_policy() => Drive::Policy,
            // A bundle that failed to load never turns into silent hold steps.
            StepDrive::PolicyOrHold if let Some(why) = rollout.policy_error() => {
                send(
                    Event::WorkerError(format!("no policy to run: {why}")),
                    false,
                );
                return format!("stopped after {i} steps: no policy");
            }
            StepDrive::PolicyOrHold => match rollout.tcp() {
                Some(tcp) => Drive::Manual {
                    action: twist_action(tcp, [0.0; 6], true, DT),
                    source: FrameSource::Script,
                },
                None => return "no episode started".into(),
            },
            StepDrive::Teleop {
                twist,
                gripper_open,
            } => match rollout.tcp() {
                Some(tcp) => Drive::Manual {
                    action: twist_action(tcp, *twist, *gripper_open, DT),
                    source: FrameSource::Teleop,
                },
                None => return "no episode started".into(),
            },
        };
        match rollout.step(d) {
            Ok(report) => send(Event::Stepped(Box::new(report)), false),
            // The operator's stop (or a signal) interrupted the step: not an error.
            Err(e) if is_stop(&e) => return format!("stopped by the operator after {i} steps"),
            Err(e) => {
                send(Event::WorkerError(format!("{e:#}")), false);
                return format!("stopped by an error after {i} steps");
            }
        }
        if until_done && rollout.is_done() {
            return format!("all subgoals done after {} steps", i + 1);
        }
        if paced {
            let period = Duration::from_secs_f64(DT);
            if let Some(rest) = period.checked_sub(started.elapsed()) {
                std::thread::sleep(rest);
            }
        }
    }
    format!("ran {n} steps")
}

/// Whether a step failed because a stop is in force.
fn is_stop(e: &anyhow::Error) -> bool {
    e.chain()
        .any(|c| matches!(c.downcast_ref::<RobotError>(), Some(RobotError::Stopped(_))))
}

fn handle(rollout: &mut Rollout, cmd: RobotCmd, send: &dyn Fn(Event, bool)) {
    match cmd {
        RobotCmd::Begin {
            plan,
            scene,
            mut meta,
            sink,
        } => {
            meta.policy = rollout.policy_ref();
            meta.robot_kind = rollout.robot_kind();
            meta.points_source = Some(rollout.points_source());
            let sink = match sink.map(|f| f(&meta)).transpose() {
                Ok(s) => s,
                Err(e) => return send(Event::WorkerError(format!("cannot record: {e:#}")), true),
            };
            let recording = sink.is_some();
            match rollout.begin(plan, scene, sink) {
                Ok(previous) => {
                    if let Some(p) = previous {
                        send(
                            Event::Notice(format!("closed unsaved episode {}", p.display())),
                            false,
                        );
                    }
                    send(
                        Event::RobotReady(format!(
                            "{} reset to {} seed {}{}",
                            rollout.robot_kind(),
                            scene.task,
                            scene.seed,
                            if recording { ", recording" } else { "" }
                        )),
                        true,
                    );
                }
                Err(e) => send(Event::WorkerError(format!("{e:#}")), true),
            }
        }
        RobotCmd::Steps { .. } => send(Event::WorkerError("nested run".into()), true),
        RobotCmd::Pause => send(Event::Notice("paused".into()), true),
        RobotCmd::Estop => match rollout.estop() {
            Ok(()) => send(
                Event::Notice("E-STOP: robot stopped; R recovers, then x resets".into()),
                true,
            ),
            Err(e) => send(Event::WorkerError(format!("e-stop: {e:#}")), true),
        },
        RobotCmd::Recover(recovery) => {
            let what = if recovery.unlock_protective_stop {
                "recover and unlock"
            } else {
                "recover"
            };
            match rollout.recover(recovery) {
                Ok(()) => send(
                    Event::Recovered(format!(
                        "{what}: {} recovered{}: ready (nothing moved; x resets)",
                        rollout.robot_kind(),
                        if recovery.unlock_protective_stop {
                            ", protective stop unlocked"
                        } else {
                            ""
                        }
                    )),
                    true,
                ),
                Err(e) => send(Event::WorkerError(format!("{what} failed: {e:#}")), true),
            }
        }
        RobotCmd::ForceSwitch => {
            rollout.force_switch();
            send(
                Event::Notice("the next step ends the current subgoal".into()),
                true,
            );
        }
        RobotCmd::Hold(h) => {
            rollout.set_hold(h);
            send(
                Event::Notice(if h {
                    "holding the subgoal".into()
                } else {
                    "switcher on auto".into()
                }),
                true,
            );
        }
        RobotCmd::Tau(t) => {
            let t = rollout.set_tau(t);
            send(Event::Notice(format!("tau = {t:.2}")), true);
        }
        RobotCmd::Operator(operator) => match rollout.set_operator(operator) {
            Ok(()) => send(
                Event::Control {
                    operator,
                    step: rollout.step_count(),
                },
                true,
            ),
            Err(e) => send(Event::WorkerError(format!("{e:#}")), true),
        },
        RobotCmd::Mark => match rollout.mark_subgoal_end() {
            Ok(frame) => send(
                Event::Marked(frame, (!rollout.is_done()).then(|| rollout.subgoal())),
                true,
            ),
            Err(e) => send(Event::WorkerError(format!("{e:#}")), true),
        },
        RobotCmd::Finish { success, source } => {
            let frames = rollout.step_count();
            match rollout.finish(success) {
                Ok(Some((path, success))) => send(
                    Event::EpisodeClosed {
                        path,
                        frames,
                        source,
                        success,
                    },
                    true,
                ),
                Ok(None) => send(Event::WorkerError("nothing is being recorded".into()), true),
                Err(e) => send(
                    Event::WorkerError(format!("saving the episode failed: {e:#}")),
                    true,
                ),
            }
        }
        RobotCmd::LoadPolicy(dir) => {
            let label = dir.display().to_string();
            let report = load_policy(rollout, &dir, &label, None);
            send(Event::PolicyStatus(report), true);
        }
        RobotCmd::LoadPolicyFor { task, source } => {
            let report = match crate::policy_choice::choose(&source, task) {
                Ok(choice) => load_policy(rollout, &choice.dir, &choice.label(), choice.note(task)),
                Err(e) => {
                    let why = format!("{e:#}");
                    rollout.set_policy_failed(why.clone());
                    PolicyReport::Failed(why)
                }
            };
            send(Event::PolicyStatus(report), true);
        }
        RobotCmd::Perception(cmd) => send(super::perception::handle(rollout, cmd), true),
    }
}

/// Loads the bundle in `dir` (kept when it is the one loaded); `label` says where it came from.
fn load_policy(
    rollout: &mut Rollout,
    dir: &Path,
    label: &str,
    note: Option<String>,
) -> PolicyReport {
    let describe = match rollout.policy_dir().filter(|d| d == dir) {
        Some(_) => rollout.describe_policy().unwrap_or_default(),
        None => {
            match crate::policy_runner::load(dir, &rollout.robot_kind(), rollout.gripper_feedback())
            {
                Ok(p) => rollout.set_policy(Some(p)).unwrap_or_default(),
                Err(e) => {
                    let why = format!("{e:#}");
                    rollout.set_policy_failed(why.clone());
                    return PolicyReport::Failed(why);
                }
            }
        }
    };
    PolicyReport::Loaded {
        line: format!("{label}: {describe}"),
        tau: rollout.tau(),
        note,
    }
}
