//! `sadp-tui metrics --predict`: re-scores held-out demonstrations along their labels (teacher
//! forcing) with a policy bundle, the given one or each episode's task's bundle
//! (`crate::policy_choice`).

use std::collections::HashMap;
use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use indicatif::{ProgressBar, ProgressStyle};

use sadp_core::{EpisodeMeta, Frame, LabelSet, Observation, Pose, Proprio, TaskId};
use sadp_sessions::StepRecord;

use super::eval_scenes::{is_trained_scene, seen_episodes_note};
use crate::config::GlobalArgs;
use crate::policy_runner::PolicyRunner;

/// One held-out episode as read.
pub(crate) struct Loaded {
    pub(crate) name: String,
    pub(crate) meta: EpisodeMeta,
    pub(crate) steps: Vec<StepRecord>,
    pub(crate) labels: LabelSet,
    pub(crate) label_source: String,
}

/// The observation a recorded step was taken from.
fn observation(step: &StepRecord) -> Result<Observation> {
    let f: &Frame = &step.frame;
    let p = &f.proprio;
    if p.len() != 20 {
        bail!("frame {}: {} proprio values, expected 20", f.step, p.len());
    }
    let v = |r: std::ops::Range<usize>| p[r].iter().map(|&x| f64::from(x)).collect::<Vec<_>>();
    let arr6 = |r: std::ops::Range<usize>| -> [f64; 6] { v(r).try_into().unwrap_or([0.0; 6]) };
    let tcp = Pose::new(
        [f64::from(p[12]), f64::from(p[13]), f64::from(p[14])],
        [
            f64::from(p[15]),
            f64::from(p[16]),
            f64::from(p[17]),
            f64::from(p[18]),
        ],
    )
    .with_context(|| format!("frame {}: TCP pose in proprio", f.step))?;
    Ok(Observation {
        t: f.t,
        proprio: Proprio {
            joint_positions: arr6(0..6),
            joint_velocities: arr6(6..12),
            tcp,
            gripper: f64::from(p[19]),
        },
        target_points: step.target_points.clone(),
        rgb: None,
        depth: None,
    })
}

/// Episodes with a score (p_t, or None) per frame.
pub(crate) type Scored = Vec<(Loaded, Vec<Option<f32>>)>;

/// The bundle folder of each episode: `explicit`, else its task's choice.
fn bundle_dirs(
    global: &GlobalArgs,
    explicit: Option<PathBuf>,
    episodes: &[Loaded],
) -> Result<Vec<(PathBuf, String)>> {
    let Some(mut source) = global.policy_source() else {
        bail!("--predict needs a policy bundle, and --no-policy loads none");
    };
    if explicit.is_some() {
        source.explicit = explicit;
    }
    episodes
        .iter()
        .map(|ep| {
            let task: TaskId = ep.meta.scene.parse().map_err(|e| {
                anyhow::anyhow!(
                    "{}: {e}; bundles: {} (pass --predict BUNDLE)",
                    ep.name,
                    crate::policy_choice::bundles_line(&source)
                )
            })?;
            let choice = crate::policy_choice::choose(&source, task)?;
            if let Some(note) = choice.note(task) {
                tracing::warn!("{note}");
            }
            Ok((choice.dir.clone(), choice.label()))
        })
        .collect()
}

/// Runs each episode's bundle along the demonstration with the labelled subgoal active
/// (teacher forcing) and collects p_t per frame; also returns the bundles used and, when some
/// episodes were recorded on scenes their bundle trained on, the warning that says so.
pub(crate) fn predict_all(
    global: &GlobalArgs,
    explicit: Option<PathBuf>,
    episodes: Vec<Loaded>,
) -> Result<(Scored, Vec<String>, Option<String>)> {
    let dirs = bundle_dirs(global, explicit, &episodes)?;
    let kind = episodes
        .first()
        .map(|e| e.meta.robot_kind.clone())
        .unwrap_or_default();
    // Each bundle loads once, before any frame is scored (a bad one fails first).
    let mut runners: HashMap<PathBuf, PolicyRunner> = HashMap::new();
    let mut names: Vec<String> = Vec::new();
    for (dir, label) in &dirs {
        if !runners.contains_key(dir) {
            // Offline scoring drives no gripper: the bundle's own feedback is taken as given.
            let gripper = sadp_robot::GripperFeedback::Position;
            runners.insert(
                dir.clone(),
                crate::policy_runner::load(dir, &kind, gripper)?,
            );
            names.push(label.clone());
        }
    }
    // Episodes recorded on scenes their bundle trained on (bundles that record their scenes).
    let seen: Vec<String> = episodes
        .iter()
        .zip(&dirs)
        .filter(|(ep, (dir, _))| {
            let trained = ep
                .meta
                .scene
                .parse::<TaskId>()
                .ok()
                .and_then(|task| runners.get(dir)?.trained_scenes(task));
            trained.is_some_and(|r| is_trained_scene(r, ep.meta.seed))
        })
        .map(|(ep, _)| ep.name.clone())
        .collect();
    let note = seen_episodes_note(&seen, episodes.len());
    if let Some(note) = &note {
        tracing::warn!("{note}");
    }
    let total: u64 = episodes.iter().map(|e| e.steps.len() as u64).sum();
    let bar = ProgressBar::new(total).with_style(
        ProgressStyle::with_template("predict {bar:40} {pos}/{len} frames ({eta})")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let mut out = Vec::with_capacity(episodes.len());
    for (ep, (dir, _)) in episodes.into_iter().zip(&dirs) {
        let runner = runners
            .get_mut(dir)
            .with_context(|| format!("no runner for {}", dir.display()))?;
        // The recorded points are the plan's objects': the bundle must have learned from those.
        let objects = runner
            .target_objects(&ep.meta.plan)
            .with_context(|| format!("predicting along {}", ep.name))?;
        if objects.len() != ep.meta.plan.objects.len() {
            bail!(
                "predicting along {}: its points include {}, which bundle {} never saw; \
                 predict with a bundle trained on such episodes",
                ep.name,
                ep.meta
                    .plan
                    .objects
                    .iter()
                    .filter(|o| !objects.contains(o))
                    .cloned()
                    .collect::<Vec<_>>()
                    .join(", "),
                dir.display()
            );
        }
        runner.begin(&ep.meta.plan)?;
        let scores = predict_episode(runner, &ep, &bar)
            .with_context(|| format!("predicting along {}", ep.name))?;
        out.push((ep, scores));
    }
    bar.finish();
    Ok((out, names, note))
}

fn predict_episode(
    runner: &mut PolicyRunner,
    ep: &Loaded,
    bar: &ProgressBar,
) -> Result<Vec<Option<f32>>> {
    let mut scores = Vec::with_capacity(ep.steps.len());
    let mut history: Vec<Observation> = Vec::with_capacity(2);
    for (f, step) in ep.steps.iter().enumerate() {
        if history.len() == 2 {
            history.remove(0);
        }
        history.push(observation(step)?);
        let subgoal = ep.labels.segment_of(f as u32).unwrap_or(0);
        let Some(p) = runner.infer(&history, subgoal)?.p_t else {
            bail!("the bundle has no continuation head (variant without p_t)");
        };
        scores.push(Some(p));
        bar.inc(1);
    }
    Ok(scores)
}
