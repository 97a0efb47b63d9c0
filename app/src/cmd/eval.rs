//! `sadp-tui eval`: success rates of a policy bundle per task over E episodes × seeds, with
//! predicted or oracle subgoal switching (paper Table I, Table IV's oracle rows).
//!
//! Every rollout runs through the shared control loop ([`crate::rollout::Rollout`]) with a stepped
//! clock. Success is the simulator's task predicate after the episode (the switcher finished or
//! `--max-steps` reached). Oracle switching (`--switch oracle`) disables the predicted switch
//! (tau 0: no score is below it) and forces the switch when the simulator's completion predicate
//! of the active subgoal holds and the arm has come to rest ([`super::judge::OracleSwitch`]),
//! i.e. the "Oracle Transition" ablation.

use std::collections::HashMap;
use std::path::PathBuf;
use std::sync::Arc;

use anyhow::{Context, Result, bail};
use indicatif::{ProgressBar, ProgressStyle};

use sadp_annotate::{Provenance, SeedSuccess, SubgoalProgress, TaskSuccess, eval_report, table1};
use sadp_core::{SteppedClock, TaskId};
use sadp_robot::SceneSpec;
use sadp_sessions::Store;

use super::eval_json::{RunInfo, TaskBundle, results_json, write_json};
use super::eval_record::{Clamps, EpisodeOutcome, episode_notes, record_sink, register};
use super::eval_scenes::{scene_seed, seen_scenes_note};
use super::judge::{OracleSwitch, Settle, advance, gripper_opening, judge, open_judged};
use super::judge::{subgoal_complete, task_succeeded};
use super::takeover::{Stall, TakeOverArg, Takeover, check_training_side, correct};
use crate::config::GlobalArgs;
use crate::policy_choice::{bundles_line, choose};
use crate::policy_runner::PolicyRunner;
use crate::rerun_log::RerunLog;
use crate::robots::RobotKind;
use crate::rollout::{Rollout, Ticker};

/// How the active subgoal advances during evaluation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub(crate) enum SwitchArg {
    /// p_t < tau (the bundle's continuation head).
    Predicted,
    /// The simulator's completion predicate of the active subgoal, once the arm is at rest.
    Oracle,
}

/// Options of `sadp-tui eval`.
#[derive(Debug, clap::Args)]
pub(crate) struct EvalArgs {
    /// Task(s), comma separated (snake_case, e.g. put_rubbish_in_bin).
    #[arg(long, value_delimiter = ',', required = true)]
    pub(crate) task: Vec<String>,
    /// Episodes per seed.
    #[arg(long, default_value_t = 20)]
    pub(crate) episodes: u32,
    /// Evaluation seeds, comma separated. Episode e of seed s runs scene seed s·100000 + e; scenes
    /// of the bundle's training set are warned (seed 0's for bundles that do not record them:
    /// `generate --seed 0` records those as demonstrations).
    #[arg(long, value_delimiter = ',', default_value = "1,2,3")]
    pub(crate) seeds: Vec<u64>,
    /// Policy bundle folder for every task [default: the global --policy, else per task the
    /// bundle deployed for it, policies/<task>, policies/default].
    #[arg(long, value_name = "DIR")]
    pub(crate) policy: Option<PathBuf>,
    /// Subgoal switching.
    #[arg(long, value_enum, default_value_t = SwitchArg::Predicted)]
    pub(crate) switch: SwitchArg,
    /// Robot backend; the simulator judges success [default: the global --robot].
    #[arg(long, value_enum)]
    pub(crate) robot: Option<RobotKind>,
    /// Continuation threshold of predicted switching for every task, in [0, 1] [default: each
    /// bundle's `tau`, policy.json]. What `scripts/calibrate-tau.sh` sweeps on validation scenes;
    /// refused with `--switch oracle`, which switches on no score.
    #[arg(long, value_name = "TAU")]
    pub(crate) tau: Option<f32>,
    /// Step limit per rollout (paper: 150 on the real robot).
    #[arg(long, default_value_t = 150)]
    pub(crate) max_steps: u32,
    /// Model name in the Table I row.
    #[arg(long, default_value = "SADP")]
    pub(crate) model: String,
    /// Folder for the Markdown report [default: <data folder>/reports/eval].
    #[arg(long, value_name = "DIR")]
    pub(crate) out: Option<PathBuf>,
    /// Also write the results as JSON to this file (bundle, switching, per-task per-seed
    /// successes, mean and std), for scripts such as sadp-experiments.
    #[arg(long, value_name = "FILE")]
    pub(crate) json: Option<PathBuf>,
    /// Record every rollout as an episode in the store (`<data>/episodes/`), registered with the
    /// judge's verdict and its recorded subgoal switches as the first labels, to replay in Rerun,
    /// open in the TUI or queue for retraining; `--json` names each episode's file.
    #[arg(long)]
    pub(crate) record: bool,
    /// Correct stalled rollouts (needs --record; training-side scenes only, refused on any other):
    /// `scripted`, the scripted executor finishes the task from the state the policy left — the
    /// stand-in for a person taking over (issue 32; the episode's frames after it are the
    /// operator's, and a rollout that still fails is recorded as rejected).
    #[arg(long, value_enum, value_name = "OPERATOR", requires = "record")]
    pub(crate) take_over: Option<TakeOverArg>,
    /// With --take-over: steps the active subgoal may last before the operator takes over.
    #[arg(long, default_value_t = 40, value_name = "STEPS")]
    pub(crate) take_over_after: u32,
}

pub(crate) fn run(global: &GlobalArgs, args: EvalArgs) -> Result<()> {
    let robot_kind = args.robot.unwrap_or(global.robot);
    if args.episodes == 0 || args.seeds.is_empty() {
        bail!("--episodes and --seeds must not be empty");
    }
    check_tau(args.tau, args.switch)?;
    let Some(mut source) = global.policy_source() else {
        bail!("eval runs a policy bundle, and --no-policy loads none");
    };
    if let Some(dir) = &args.policy {
        source.explicit = Some(dir.clone());
    }
    let tasks: Vec<TaskId> = args
        .task
        .iter()
        .map(|t| {
            t.parse::<TaskId>()
                .map_err(|e| anyhow::anyhow!("--task {t}: {e}; bundles: {}", bundles_line(&source)))
        })
        .collect::<Result<_>>()?;
    let robot = open_judged(robot_kind)?;
    let kind = robot.kind().to_owned();
    let points = robot.points_source().to_owned();
    let gripper = robot.gripper_feedback();
    // Every task's bundle is chosen and loaded (once per folder) before the first episode.
    let mut pool: HashMap<PathBuf, PolicyRunner> = HashMap::new();
    let mut bundles: Vec<TaskBundle> = Vec::with_capacity(tasks.len());
    // Warnings of evaluation scenes the bundles were trained on, one per distinct text.
    let mut seen: Vec<String> = Vec::new();
    for &task in &tasks {
        let choice = choose(&source, task)?;
        if let Some(note) = choice.note(task) {
            tracing::warn!("{note}");
        }
        if !pool.contains_key(&choice.dir) {
            let runner = crate::policy_runner::load(&choice.dir, &kind, gripper)?;
            pool.insert(choice.dir.clone(), runner);
        }
        let runner = &pool[&choice.dir];
        let note = seen_scenes_note(
            task,
            runner.trained_scenes(task),
            &args.seeds,
            args.episodes,
        );
        if let Some(note) = note.filter(|n| !seen.contains(n)) {
            seen.push(note);
        }
        bundles.push(TaskBundle {
            dir: choice.dir.clone(),
            label: choice.label(),
            describe: match args.tau {
                Some(t) => format!("{}; --tau {t:.2}", runner.describe()),
                None => runner.describe(),
            },
            tau: (args.switch == SwitchArg::Predicted).then(|| args.tau.unwrap_or(runner.tau())),
            policy: runner.policy_ref(),
        });
    }
    // After the bundles load, so that a run refused for its bundle stays one line.
    for note in &seen {
        tracing::warn!("{note}");
    }
    let ticker = Ticker::Stepped {
        clock: Arc::new(SteppedClock::new(0.0)),
        dt: 0.1,
    };
    let mut rollout = Rollout::new(robot, ticker, RerunLog::off());
    judge(&mut rollout)?; // a robot no judge sees: one line before the first episode
    if args.take_over.is_some() {
        super::takeover::check_scene(&rollout)?; // likewise a robot the operator cannot see
    }
    let data_dir = global.data_dir();
    let store = args
        .record
        .then(|| Store::open(&data_dir))
        .transpose()
        .with_context(|| format!("--record: opening the store in {}", data_dir.display()))?;

    let total = tasks.len() as u64 * args.seeds.len() as u64 * u64::from(args.episodes);
    let bar = ProgressBar::new(total).with_style(
        ProgressStyle::with_template("eval {msg} {bar:40} {pos}/{len} episodes ({eta})")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let mut results = Vec::with_capacity(tasks.len());
    let mut progress = Vec::with_capacity(tasks.len());
    let mut refused = 0u32;
    // --take-over: the scenes left out as not training-side (one reason each).
    let mut skipped: Vec<String> = Vec::new();
    let mut outcomes: Vec<Vec<EpisodeOutcome>> = Vec::with_capacity(tasks.len());
    for (&task, bundle) in tasks.iter().zip(&bundles) {
        if rollout.policy_dir().as_ref() != Some(&bundle.dir) {
            if let Some(old) = rollout.take_policy() {
                pool.insert(old.bundle_dir(), old);
            }
            rollout.set_policy(pool.remove(&bundle.dir));
        }
        // --take-over: the scenes this bundle was trained on (its training side).
        let trained = rollout.policy_trained_scenes(task);
        let plan = sadp_planner::plan_for_task(task, task.instruction())
            .with_context(|| format!("the built-in plan of {}", task.name()))?;
        let mut seeds = Vec::with_capacity(args.seeds.len());
        let texts = plan.subgoals.iter().map(|s| s.text.clone()).collect();
        let mut reach = SubgoalProgress::new(task.name(), texts);
        let mut episodes = Vec::new();
        for &seed in &args.seeds {
            bar.set_message(format!("{} seed {seed}", task.name()));
            let (mut successes, mut ran) = (0, 0);
            for e in 0..args.episodes {
                let scene = SceneSpec {
                    task,
                    seed: scene_seed(seed, e),
                };
                if args.take_over.is_some() {
                    // Never run, so never corrected: a scene the bundle was not trained on.
                    if let Err(e) = check_training_side(task.name(), trained.as_deref(), scene.seed)
                    {
                        skipped.push(e.to_string());
                        bar.inc(1);
                        continue;
                    }
                }
                ran += 1;
                let (dir, policy) = (&data_dir, &bundle.policy);
                let sink = match &store {
                    Some(_) => Some(record_sink(dir, &plan, scene, policy, &kind, &points)?),
                    None => None,
                };
                if let Err(err) = rollout.begin(plan.clone(), scene, sink) {
                    if !perception_failed(&err) {
                        return Err(err);
                    }
                    // The camera shows no target at the start (no cluster named, none in view):
                    // that episode fails, as a target lost later in it does.
                    bar.suspend(|| {
                        tracing::warn!(
                            "{} seed {seed} episode {e}: ended as a failure before its first step: {err:#}",
                            task.name()
                        )
                    });
                    reach.add(0, 0);
                    episodes.push(EpisodeOutcome::not_started(seed, scene.seed));
                    bar.inc(1);
                    continue;
                }
                let mut subgoals: Vec<u32> = Vec::new();
                // Oracle switching: tau 0, no score is below it (`bundle.tau` is None).
                rollout.set_tau(bundle.tau.unwrap_or(0.0));
                let mut reached = 0;
                let mut stall = Stall::new(args.take_over_after);
                let mut correction: Option<Takeover> = None;
                let mut oracle = OracleSwitch::default();
                let (mut settle, mut clamps) = (Settle::default(), Clamps::default());
                for _ in 0..args.max_steps {
                    advance(judge(&mut rollout)?, &plan.subgoals, &mut reached)?;
                    let done = rollout.is_done();
                    let Some(drive) = settle.next(done, || task_succeeded(judge(&mut rollout)?))?
                    else {
                        break;
                    };
                    if args.switch == SwitchArg::Oracle
                        && let Some(sg) = plan.subgoals.get(rollout.subgoal())
                    {
                        let holds = subgoal_complete(judge(&mut rollout)?, sg)?;
                        let gripper = gripper_opening(judge(&mut rollout)?)?;
                        if oracle.update(holds, rollout.tcp().map(|p| p.position), gripper) {
                            rollout.force_switch();
                        }
                    }
                    let step = rollout.step(drive);
                    if let Ok(report) = &step {
                        settle.stepped(report.action);
                        subgoals.push(report.subgoal as u32);
                        clamps.add(&report.clamped);
                    }
                    if args.take_over.is_some()
                        && step.is_ok()
                        && stall.step(rollout.subgoal())
                        && !rollout.is_done()
                    {
                        let t =
                            correct(&mut rollout, &plan, &mut reached, &mut subgoals, scene.seed)?;
                        correction = Some(t);
                        break;
                    }
                    if let Err(err) = step {
                        // The robot refused the policy's action (unreachable target, limits):
                        // the episode ends as a failure; anything else aborts the evaluation.
                        if !err
                            .chain()
                            .any(|c| c.downcast_ref::<sadp_robot::RobotError>().is_some())
                        {
                            return Err(err);
                        }
                        refused += 1;
                        bar.suspend(|| {
                            tracing::warn!(
                                "{} seed {seed} episode {e}: ended as a failure at step {}: {err:#}",
                                task.name(),
                                rollout.step_count()
                            )
                        });
                        break;
                    }
                }
                advance(judge(&mut rollout)?, &plan.subgoals, &mut reached)?;
                let mut success = task_succeeded(judge(&mut rollout)?)?;
                // Out of steps (or refused) without success: the operator finishes it.
                if args.take_over.is_some() && correction.is_none() && !success {
                    let t = correct(&mut rollout, &plan, &mut reached, &mut subgoals, scene.seed)?;
                    correction = Some(t);
                    success = task_succeeded(judge(&mut rollout)?)?;
                }
                reach.add(reached, rollout.subgoal());
                if success {
                    successes += 1;
                }
                let file = match &store {
                    Some(store) => register(store, &mut rollout, &plan, &subgoals, success)?,
                    None => None,
                };
                if let (Some(store), Some(path), Some(_)) = (&store, &file, args.take_over) {
                    super::takeover::review(store, path, success, correction.as_ref())?;
                }
                episodes.push(EpisodeOutcome {
                    seed,
                    scene: scene.seed,
                    success,
                    steps: rollout.step_count(),
                    reached: Some(reached),
                    active_at_end: rollout.subgoal(),
                    clamps,
                    file,
                    takeover: correction.map(|t| t.after_step),
                });
                bar.inc(1);
            }
            seeds.push(SeedSuccess {
                seed,
                successes,
                episodes: ran,
            });
        }
        results.push(TaskSuccess {
            task: task.name().to_owned(),
            seeds,
        });
        outcomes.push(episodes);
        progress.push(reach);
    }
    bar.finish_with_message("done");
    if args.take_over.is_some() {
        super::takeover::no_training_scene(&skipped, total as usize)?;
    }
    print!("{}", table1(&args.model, &results));
    for (task, episodes) in tasks.iter().zip(&outcomes) {
        for line in episode_notes(task.name(), episodes, store.is_some()) {
            println!("{line}");
        }
        let takeovers = episodes.iter().filter(|e| e.takeover.is_some()).count();
        if let Some(line) = super::takeover::corrected_line(task.name(), takeovers, episodes.len())
        {
            println!("{line}");
        }
    }
    if let Some(store) = &store {
        let n: usize = outcomes.iter().map(Vec::len).sum();
        println!(
            "recorded: {n} episodes in {} (registered in the store)",
            store.episodes_dir().display()
        );
    }
    for p in &progress {
        if let Some((k, lost)) = p.bottleneck() {
            println!(
                "{}: {lost} of {} episodes stopped before subgoal {} ({:?})",
                p.task,
                p.episodes,
                k + 1,
                p.subgoals[k]
            );
        }
    }
    let prov = Provenance {
        bundle: bundles_text(&tasks, &bundles),
        dataset: format!("simulator scenes, {} episodes per seed", args.episodes),
        seeds: args.seeds.clone(),
        notes: vec![
            format!("switching: {:?}", args.switch).to_lowercase(),
            format!("episodes ended early because the robot refused an action: {refused}"),
            format!(
                "robot: {}, step limit {}",
                robot_kind.name(),
                args.max_steps
            ),
        ]
        .into_iter()
        .chain(seen)
        .collect(),
    };
    let out = super::report_dir(global, args.out.as_deref(), "eval");
    std::fs::create_dir_all(&out)
        .with_context(|| format!("creating the report folder {}", out.display()))?;
    let path = out.join("eval.md");
    std::fs::write(&path, eval_report(&prov, &args.model, &results, &progress))
        .with_context(|| format!("writing {}", path.display()))?;
    println!("report: {}", path.display());
    if let Some(json) = &args.json {
        let value = results_json(
            &run_info(&args),
            robot_kind.name(),
            &bundles,
            refused,
            &results,
            &progress,
            &outcomes,
        );
        write_json(json, &value)?;
        println!("json: {}", json.display());
    }
    Ok(())
}

/// Whether `err` is perception's (no target points): an episode's failure, not the run's.
fn perception_failed(err: &anyhow::Error) -> bool {
    err.chain().any(|c| {
        matches!(
            c.downcast_ref::<sadp_robot::RobotError>(),
            Some(sadp_robot::RobotError::Perception(_))
        )
    })
}

/// `--tau` is a threshold in [0, 1], and only predicted switching has one.
fn check_tau(tau: Option<f32>, switch: SwitchArg) -> Result<()> {
    match tau {
        Some(t) if !(0.0..=1.0).contains(&t) => bail!("--tau {t}: the threshold must be in [0, 1]"),
        Some(_) if switch == SwitchArg::Oracle => {
            bail!("--tau is the threshold of predicted switching; --switch oracle uses none")
        }
        _ => Ok(()),
    }
}

/// `--json`'s description of the run.
fn run_info(args: &EvalArgs) -> RunInfo<'_> {
    RunInfo {
        model: &args.model,
        switch: format!("{:?}", args.switch).to_lowercase(),
        episodes: args.episodes,
        seeds: &args.seeds,
        max_steps: args.max_steps,
    }
}

/// The bundles in the report: one, or per task when they differ.
fn bundles_text(tasks: &[TaskId], bundles: &[TaskBundle]) -> String {
    let one = |b: &TaskBundle| format!("{} ({})", b.label, b.describe);
    match bundles.first() {
        Some(first) if bundles.iter().all(|b| b.dir == first.dir) => one(first),
        _ => tasks
            .iter()
            .zip(bundles)
            .map(|(t, b)| format!("{t}: {}", one(b)))
            .collect::<Vec<_>>()
            .join("; "),
    }
}

#[cfg(test)]
#[path = "eval_tests.rs"]
mod tests;
