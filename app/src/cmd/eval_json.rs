//! `sadp-tui eval --json`: the evaluation as JSON (bundle, switching, per-task per-seed
//! successes, mean and std, each episode's outcome), for scripts such as sadp-experiments.

use anyhow::{Context, Result};
use sadp_annotate::{SubgoalProgress, TaskSuccess};

use super::eval::{EvalArgs, TaskBundle};
use super::eval_record::EpisodeOutcome;

/// The evaluation as JSON (`--json`): the first task's bundle at the top, each task's with it.
pub(crate) fn results_json(
    args: &EvalArgs,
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
        "switch": format!("{:?}", args.switch).to_lowercase(),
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
