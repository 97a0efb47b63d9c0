//! `sadp-tui eval`'s record of each rollout: the per-episode outcomes of `--json`, the failed
//! scenes line, and `--record` (every rollout kept in the store as an episode).

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};

use sadp_core::{EpisodeMeta, Plan, RECORDER_VERSION};
use sadp_robot::SceneSpec;
use sadp_sessions::Store;

use crate::recorder::EpisodeSink;
use crate::rollout::Rollout;
use crate::workers::sink::sink_factory;
use crate::workers::store::register_labelled;

/// One rollout of the evaluation (`--json`'s `episodes`).
#[derive(Debug, Clone, serde::Serialize)]
pub(crate) struct EpisodeOutcome {
    /// Evaluation seed.
    pub(crate) seed: u64,
    /// Scene seed (`seed * 100000 + episode`).
    pub(crate) scene: u64,
    pub(crate) success: bool,
    /// Control steps run.
    pub(crate) steps: u32,
    /// Subgoals whose completion predicate held in order (simulator only).
    pub(crate) reached: Option<usize>,
    /// The active subgoal at the end (0-based; the plan's length when it finished).
    pub(crate) active_at_end: usize,
    /// The recorded episode file (`--record`).
    pub(crate) file: Option<PathBuf>,
}

/// The scenes that failed, in one line (None when none did); without `--record` it says how to
/// keep them, with it the episodes' files say where they are.
pub(crate) fn failed_line(
    task: &str,
    episodes: &[EpisodeOutcome],
    recorded: bool,
) -> Option<String> {
    let failed: Vec<String> = episodes
        .iter()
        .filter(|e| !e.success)
        .map(|e| e.scene.to_string())
        .collect();
    (!failed.is_empty()).then(|| {
        let hint = if recorded {
            ""
        } else {
            " (the same command with --record keeps them in the store)"
        };
        format!(
            "{task}: {} of {} failed, scenes {}{hint}",
            failed.len(),
            episodes.len(),
            failed.join(", ")
        )
    })
}

/// The episode file for a recorded rollout (`--record`), with the metadata of an operator's.
pub(crate) fn record_sink(
    data_dir: &Path,
    plan: &Plan,
    scene: SceneSpec,
    policy: &sadp_core::PolicyRef,
    robot_kind: &str,
) -> Result<Box<dyn EpisodeSink>> {
    let meta = EpisodeMeta {
        instruction: plan.instruction.clone(),
        plan: plan.clone(),
        robot_kind: robot_kind.to_owned(),
        scene: scene.task.name().to_owned(),
        seed: scene.seed,
        policy: Some(policy.clone()),
        recorder_version: RECORDER_VERSION.to_owned(),
        success: None,
        start_time: crate::time::rfc3339_now(),
    };
    sink_factory(data_dir.to_path_buf(), false)(&meta)
}

/// Closes the recorded rollout with `success` and registers it with the recorded subgoal
/// switches as its first labels (without labels when they are refused: the file is kept).
pub(crate) fn register(
    store: &Store,
    rollout: &mut Rollout,
    plan: &Plan,
    subgoals: &[u32],
    success: bool,
) -> Result<Option<PathBuf>> {
    let Some((path, _)) = rollout.finish(Some(success))? else {
        return Ok(None);
    };
    match crate::labels::from_subgoals(plan, subgoals) {
        Ok(labels) => {
            register_labelled(
                store,
                &path,
                &labels,
                "eval",
                "recorded subgoal switches (eval)",
            )?;
        }
        Err(e) => {
            store
                .register_episode(&path)
                .with_context(|| format!("registering {}", path.display()))?;
            tracing::warn!("{}: registered without labels: {e:#}", path.display());
        }
    }
    Ok(Some(path))
}
