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
    /// The steps whose action the safety limits clamped (`robots::limited`).
    pub(crate) clamps: Clamps,
    /// The recorded episode file (`--record`).
    pub(crate) file: Option<PathBuf>,
    /// `--take-over`: the step after which the scripted operator took over, if it did.
    pub(crate) takeover: Option<u32>,
}

impl EpisodeOutcome {
    /// An episode that failed before its first step (perception showed no target).
    pub(crate) fn not_started(seed: u64, scene: u64) -> Self {
        Self {
            seed,
            scene,
            success: false,
            steps: 0,
            reached: Some(0),
            active_at_end: 0,
            clamps: Clamps::default(),
            file: None,
            takeover: None,
        }
    }
}

/// How often the safety limits changed a rollout's actions: the clamped steps and the first
/// step's notes (`--json`'s `clamps`).
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub(crate) struct Clamps {
    pub(crate) steps: u32,
    pub(crate) first: Option<String>,
}

impl Clamps {
    /// Counts a step whose report carries `notes` (none: not clamped).
    pub(crate) fn add(&mut self, notes: &[String]) {
        if !notes.is_empty() {
            self.steps += 1;
            self.first.get_or_insert_with(|| notes.join("; "));
        }
    }
}

/// The lines eval prints under the table for a task: its failed scenes, then its clamped steps.
pub(crate) fn episode_notes(
    task: &str,
    episodes: &[EpisodeOutcome],
    recorded: bool,
) -> Vec<String> {
    let failed = failed_line(task, episodes, recorded);
    failed
        .into_iter()
        .chain(clamped_line(task, episodes))
        .collect()
}

/// The episodes whose actions the safety limits clamped, in one line (None when none were), so a
/// figure that the limits shaped says so.
pub(crate) fn clamped_line(task: &str, episodes: &[EpisodeOutcome]) -> Option<String> {
    let hit: Vec<&EpisodeOutcome> = episodes.iter().filter(|e| e.clamps.steps > 0).collect();
    let first = hit.first()?;
    let steps: u32 = hit.iter().map(|e| e.clamps.steps).sum();
    Some(format!(
        "{task}: the safety limits clamped {steps} steps in {} of {} episodes (first, scene {}: {})",
        hit.len(),
        episodes.len(),
        first.scene,
        first.clamps.first.as_deref().unwrap_or("")
    ))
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
    points_source: &str,
) -> Result<Box<dyn EpisodeSink>> {
    let meta = EpisodeMeta {
        instruction: plan.instruction.clone(),
        plan: plan.clone(),
        robot_kind: robot_kind.to_owned(),
        points_source: Some(points_source.to_owned()),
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

#[cfg(test)]
mod tests {
    use super::*;

    fn outcome(scene: u64, clamps: Clamps) -> EpisodeOutcome {
        EpisodeOutcome {
            seed: 7,
            scene,
            success: true,
            steps: 10,
            reached: Some(4),
            active_at_end: 4,
            clamps,
            file: None,
            takeover: None,
        }
    }

    #[test]
    fn clamped_steps_are_counted_and_said_in_one_line() {
        let mut c = Clamps::default();
        c.add(&[]);
        assert_eq!(c, Clamps::default(), "a step without notes is not clamped");
        c.add(&["tcp.z -0.0024 m clamped to workspace [0, 0.6]".to_owned()]);
        c.add(&["tcp.z -0.0010 m clamped to workspace [0, 0.6]".to_owned()]);
        assert_eq!(c.steps, 2);
        assert!(c.first.as_deref().is_some_and(|f| f.contains("-0.0024")));
        let clean = [outcome(1, Clamps::default()), outcome(2, Clamps::default())];
        assert_eq!(clamped_line("t", &clean), None);
        assert!(episode_notes("t", &clean, false).is_empty());
        let hit = [outcome(1, Clamps::default()), outcome(2, c)];
        let line = clamped_line("t", &hit).expect("a line");
        assert!(
            line.starts_with("t: the safety limits clamped 2 steps in 1 of 2 episodes")
                && line.contains("scene 2: tcp.z -0.0024"),
            "{line}"
        );
    }
}
