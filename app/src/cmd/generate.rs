//! `sadp-tui generate`: scripted, labelled demonstrations (paper §III-A) in the simulator, or
//! through the UR5e driver against `sadp-ursim --scene` (`--robot ur5e`, the paper's way of
//! making real-robot data: the same pipeline on the arm; `arm_scene.rs`). Plans the task
//! instruction (built-in planner or an LLM), executes the plan with the scripted executor, keeps
//! only the episodes the scene's judge calls successful, and writes each as an MCAP episode file
//! registered in the store with its label revision (author "generator").

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, bail};
use indicatif::{ProgressBar, ProgressStyle};
use sadp_core::{EpisodeMeta, Frame, FrameSource, Plan, RECORDER_VERSION, TaskId};
use sadp_executor::{Demonstration, ExecutorConfig, execute};
use sadp_robot::SceneSpec;
use sadp_sessions::{EpisodeWriter, EventLevel, StepRecord, Store};

use crate::config::GlobalArgs;
use crate::planners::PlannerKind;

/// Options of `sadp-tui generate`.
#[derive(Debug, clap::Args)]
pub(crate) struct GenerateArgs {
    /// Task family (e.g. put_item_in_drawer, PutRubbishInBin).
    #[arg(long)]
    task: String,
    /// Attempts to make; only the successful ones are kept.
    #[arg(long, default_value_t = 30)]
    episodes: u32,
    /// Seed of the first attempt; attempt i uses seed + i (scene placement and executor jitter).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Planner of the instruction.
    #[arg(long, value_enum, default_value_t = PlannerKind::Builtin)]
    planner: PlannerKind,
    /// Instruction to plan [default: the task family's canonical instruction].
    #[arg(long)]
    instruction: Option<String>,
    /// LLM config file [default: $SADP_CONFIG or ~/.config/sadp/config.toml].
    #[arg(long)]
    llm_config: Option<PathBuf>,
    /// Steps after which an unfinished subgoal fails the attempt.
    #[arg(long, default_value_t = 80)]
    max_steps_per_subgoal: u32,
    /// Corrective demonstrations: displace each applied travel command (nothing held) by up to
    /// this many metres per axis while recording the scripted one, so the next frame's action
    /// leads back to the path (DART; docs/FORMATS.md, "Demonstration rules"). 0: the exact path.
    #[arg(long, default_value_t = 0.0, value_name = "METRES")]
    perturbation: f64,
    /// Hesitations: the probability that a travel step (nothing held) stops the arm for one step
    /// while recording the scripted step, so a policy learns that an arm at rest mid-segment goes
    /// on (docs/FORMATS.md, "Demonstration rules"). 0: never.
    #[arg(long, default_value_t = 0.0, value_name = "P")]
    hesitation: f64,
    /// Record the points of these plan objects only (comma-separated, e.g. `item,drawer,handle`):
    /// the episodes' plan names just them, every subgoal's target among them. For demonstrations
    /// like those recorded before a plan named more (docs/FORMATS.md, "Which bundle runs").
    /// [default: every object of the plan]
    #[arg(long, value_delimiter = ',', value_name = "OBJECTS")]
    observe: Vec<String>,
    /// Hide the progress bar (the summary line is still printed).
    #[arg(long)]
    quiet: bool,
}

pub(crate) fn run(global: &GlobalArgs, args: GenerateArgs) -> anyhow::Result<()> {
    let task: TaskId = args.task.parse()?;
    let _lock = super::lock_data_folder(global, "generate")?;
    if args.episodes == 0 {
        bail!("--episodes must be at least 1");
    }
    if !(0.0..=0.05).contains(&args.perturbation) {
        bail!(
            "--perturbation {} m is outside 0..=0.05 m (a displacement per axis and step)",
            args.perturbation
        );
    }
    if !(0.0..=0.5).contains(&args.hesitation) {
        bail!(
            "--hesitation {} is outside 0..=0.5 (a probability per travel step)",
            args.hesitation
        );
    }
    let instruction = args
        .instruction
        .clone()
        .unwrap_or_else(|| task.instruction().to_owned());
    let scene_objects: Vec<String> = task
        .scene_objects()
        .iter()
        .map(|s| (*s).to_owned())
        .collect();
    let planner = crate::planners::build(args.planner, args.llm_config.as_deref())?;
    // Plan once: the instruction and the scene's objects are the same for every attempt.
    let plan = planner
        .plan(&instruction, &scene_objects)
        .with_context(|| {
            format!(
                "planning {instruction:?} with the {} planner",
                planner.name()
            )
        })?;
    let plan = if args.observe.is_empty() {
        plan
    } else {
        observe_only(plan, &args.observe)?
    };
    let mut robot = super::arm_scene::GenerateRobot::open(global.robot)?;
    let store = Store::open(&global.data_dir())
        .with_context(|| format!("opening the store in {}", global.data_dir().display()))?;
    std::fs::create_dir_all(store.episodes_dir())
        .with_context(|| format!("creating {}", store.episodes_dir().display()))?;

    let bar = if args.quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(u64::from(args.episodes))
    };
    bar.set_style(
        ProgressStyle::with_template("{spinner} {msg} [{bar:30}] {pos}/{len} ({eta})")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    let started = Instant::now();
    let mut kept = 0u32;
    let mut first_failure = None;
    for i in 0..args.episodes {
        let seed = args.seed + u64::from(i);
        bar.set_message(format!("{task} seed {seed}: kept {kept}"));
        robot
            .reset(SceneSpec { task, seed }, &plan.objects)
            .with_context(|| format!("resetting {task} seed {seed}"))?;
        let config = ExecutorConfig {
            seed,
            max_steps_per_subgoal: args.max_steps_per_subgoal,
            perturbation: args.perturbation,
            hesitation: args.hesitation,
            ..ExecutorConfig::default()
        };
        let demo = execute(robot.demo_scene(), &plan, &config)
            .map_err(|e| anyhow::anyhow!("executing {task} seed {seed}: {e}"))?;
        if let Some(e) = robot.take_error() {
            bail!("executing {task} seed {seed}: the scene's privileged view failed: {e}");
        }
        if demo.success {
            save(&store, &robot, task, seed, &plan, &demo)
                .with_context(|| format!("saving {task} seed {seed}"))?;
            kept += 1;
        } else if first_failure.is_none() {
            first_failure = demo.failure.map(|f| format!("seed {seed}: {f}"));
        }
        bar.inc(1);
    }
    bar.finish_and_clear();
    println!(
        "generate {task}: kept {kept} / {} attempted in {:.1} s on {} ({} planner, store {}){}",
        args.episodes,
        started.elapsed().as_secs_f64(),
        robot.kind(),
        planner.name(),
        store.data_dir().display(),
        first_failure
            .map(|f| format!("; first failure {f}"))
            .unwrap_or_default()
    );
    Ok(())
}

/// `plan` with its objects narrowed to `observe` (kept in the plan's order): each must be one of
/// the plan's objects, and every subgoal's target must stay among them.
fn observe_only(plan: Plan, observe: &[String]) -> anyhow::Result<Plan> {
    if let Some(unknown) = observe.iter().find(|o| !plan.objects.contains(o)) {
        bail!(
            "--observe {unknown}: not an object of the plan (its objects: {})",
            plan.objects.join(", ")
        );
    }
    if let Some(s) = plan.subgoals.iter().find(|s| !observe.contains(&s.target)) {
        bail!(
            "--observe {}: leaves out {:?}, the target of subgoal {:?}",
            observe.join(","),
            s.target,
            s.text
        );
    }
    let objects = plan
        .objects
        .iter()
        .filter(|o| observe.contains(o))
        .cloned()
        .collect();
    Ok(Plan::new(plan.instruction, objects, plan.subgoals)?)
}

/// Writes one successful demonstration and registers it with its label revision.
fn save(
    store: &Store,
    robot: &super::arm_scene::GenerateRobot,
    task: TaskId,
    seed: u64,
    plan: &Plan,
    demo: &Demonstration,
) -> anyhow::Result<()> {
    let labels = demo.labels(plan)?;
    let start_time = crate::time::rfc3339_now();
    let meta = EpisodeMeta {
        instruction: plan.instruction.clone(),
        plan: plan.clone(),
        robot_kind: robot.kind().into(),
        points_source: Some(robot.points_source()),
        scene: task.name().into(),
        seed,
        policy: None,
        recorder_version: RECORDER_VERSION.into(),
        success: Some(true),
        start_time: start_time.clone(),
    };
    let path = episode_path(&store.episodes_dir(), &start_time, task, seed);
    let mut writer = EpisodeWriter::create(&path, &meta)?;
    let mut active = u32::MAX;
    for (i, step) in demo.steps.iter().enumerate() {
        let obs = &step.observation;
        if step.subgoal_index != active {
            active = step.subgoal_index;
            let text = &plan.subgoals[active as usize].text;
            writer.write_event(
                obs.t,
                EventLevel::Info,
                &format!("subgoal {active}: {text}"),
            )?;
        }
        let action = step.action.to_array().map(|v| v as f32);
        writer.write_step(&StepRecord {
            frame: Frame {
                step: i as u32,
                t: obs.t,
                proprio: obs.proprio.to_vec(),
                action,
                subgoal_index: step.subgoal_index,
                p_t: None,
                source: FrameSource::Script,
            },
            target_points: obs.target_points.clone(),
            tcp: obs.proprio.tcp,
            rgb: None,
        })?;
    }
    let finished = writer.finish(Some(true))?;
    crate::workers::store::register_labelled(
        store,
        &finished.path,
        &labels,
        "generator",
        "scripted demonstration: subgoal segment ends",
    )?;
    Ok(())
}

fn episode_path(dir: &Path, start_time: &str, task: TaskId, seed: u64) -> PathBuf {
    let stamp = start_time.replace([':', '-', '.'], "");
    dir.join(format!("{stamp}-{}-seed{seed}.mcap", task.name()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use sadp_core::{Primitive, Subgoal};

    fn drawer_plan() -> Plan {
        let subgoal = |text: &str, primitive, target: &str| Subgoal {
            text: text.into(),
            primitive,
            target: target.into(),
        };
        Plan::new(
            "put the item in the drawer",
            ["item", "drawer", "handle", "cabinet"]
                .map(String::from)
                .to_vec(),
            vec![
                subgoal("grasp the drawer handle", Primitive::Grasp, "handle"),
                subgoal("drop the item into the drawer", Primitive::Place, "drawer"),
            ],
        )
        .unwrap()
    }

    fn names(list: &[&str]) -> Vec<String> {
        list.iter().map(|s| (*s).to_owned()).collect()
    }

    #[test]
    fn observe_keeps_the_named_objects_in_the_plans_order() {
        let plan = observe_only(drawer_plan(), &names(&["handle", "drawer", "item"])).unwrap();
        assert_eq!(plan.objects, names(&["item", "drawer", "handle"]));
        assert_eq!(plan.subgoals, drawer_plan().subgoals);
    }

    #[test]
    fn observe_refuses_an_unknown_object_and_a_missing_target() {
        let err = observe_only(drawer_plan(), &names(&["item", "lid"])).unwrap_err();
        assert_eq!(
            err.to_string(),
            "--observe lid: not an object of the plan (its objects: item, drawer, handle, cabinet)"
        );
        let err = observe_only(drawer_plan(), &names(&["item", "drawer"])).unwrap_err();
        assert_eq!(
            err.to_string(),
            "--observe item,drawer: leaves out \"handle\", the target of subgoal \"grasp the drawer handle\""
        );
    }
}
