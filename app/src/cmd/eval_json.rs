//! `sadp-tui eval --json`: the evaluation as JSON (bundle, switching, per-task per-seed
//! successes, mean and std, each episode's outcome), for scripts such as sadp-experiments.

use std::path::PathBuf;

use anyhow::{Context, Result};
use sadp_annotate::{SubgoalProgress, TaskSuccess};

use super::eval_record::EpisodeOutcome;

/// The bundle that ran a task.
#[derive(Debug, Clone)]
pub(crate) struct TaskBundle {
    pub(crate) dir: PathBuf,
    /// Where it came from (`crate::policy_choice::Choice::label`).
    pub(crate) label: String,
    pub(crate) describe: String,
    pub(crate) policy: sadp_core::PolicyRef,
    /// The threshold predicted switching ran with (`--tau`, else the bundle's); none for oracle.
    pub(crate) tau: Option<f32>,
}

/// The evaluation as JSON (`--json`): the first task's bundle at the top, each task's with it.
/// What the run was (`--json`'s top level beside the first bundle): `eval`'s options.
#[derive(Debug, Clone)]
pub(crate) struct RunInfo<'a> {
    pub(crate) model: &'a str,
    pub(crate) switch: String,
    pub(crate) episodes: u32,
    pub(crate) seeds: &'a [u64],
    pub(crate) max_steps: u32,
}

pub(crate) fn results_json(
    args: &RunInfo<'_>,
    robot: &str,
    bundles: &[TaskBundle],
    refused: u32,
    results: &[TaskSuccess],
    progress: &[SubgoalProgress],
    outcomes: &[Vec<EpisodeOutcome>],
) -> serde_json::Value {
    let tasks: Vec<serde_json::Value> = results
        .iter()
        .zip(bundles)
        .enumerate()
        .map(|(i, (t, b))| {
            let (mean, std) = t.mean_std();
            let reach = progress.iter().find(|p| p.task == t.task);
            let subgoals = reach.map(|p| {
                p.subgoals
                    .iter()
                    .enumerate()
                    .map(|(k, text)| {
                        serde_json::json!({
                            "subgoal": text,
                            "reached": p.reached[k],
                            "active_at_end": p.active_at_end[k],
                        })
                    })
                    .collect::<Vec<_>>()
            });
            let finished = reach.map(|p| p.active_at_end[p.subgoals.len()]);
            serde_json::json!({
                "subgoals": subgoals,
                "plan_finished": finished,
                "task": t.task,
                "policy": b.dir.display().to_string(),
                "bundle_id": b.policy.id,
                "bundle_hash": b.policy.hash,
                "bundle": b.describe,
                // The f32 as written (0.3, not its f64 widening 0.30000001192092896).
                "tau": b.tau.and_then(|t| t.to_string().parse::<f64>().ok()),
                "seeds": t.seeds.iter().map(|s| serde_json::json!({
                    "seed": s.seed,
                    "successes": s.successes,
                    "episodes": s.episodes,
                    "rate": s.rate(),
                })).collect::<Vec<_>>(),
                "mean": mean,
                "std": std,
                "episodes": outcomes.get(i).cloned().unwrap_or_default(),
            })
        })
        .collect();
    let first = bundles.first();
    serde_json::json!({
        "model": args.model,
        "policy": first.map(|b| b.dir.display().to_string()),
        "bundle_id": first.map(|b| b.policy.id.clone()),
        "bundle_hash": first.map(|b| b.policy.hash.clone()),
        "bundle": first.map(|b| b.describe.clone()),
        "switch": args.switch,
        "episodes": args.episodes,
        "seeds": args.seeds,
        "max_steps": args.max_steps,
        "robot": robot,
        "refused": refused,
        "scene_seed": "seed * 100000 + episode",
        "tasks": tasks,
    })
}

/// Writes `value` (pretty) to `path`, creating its folder.
pub(crate) fn write_json(path: &std::path::Path, value: &serde_json::Value) -> Result<()> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    let text = serde_json::to_string_pretty(value).context("encoding the JSON results")?;
    std::fs::write(path, text + "\n").with_context(|| format!("writing {}", path.display()))
}
