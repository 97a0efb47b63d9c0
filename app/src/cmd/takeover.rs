//! The scripted operator of `sadp-tui eval --take-over scripted` (issue 32): on training-side
//! scenes, when a policy rollout stalls — its active subgoal has lasted `--take-over-after` steps
//! — or ends without success (out of steps, or an action refused), the operator takes over (`Rollout::set_operator`, the
//! same takeover as `o` on the Rollout screen), the scripted executor finishes the task from the
//! state the policy left, and its frames are recorded as the operator's (`source` teleop). It is
//! the stand-in for a person taking over (HG-DAgger), stated as such in the episode's events.
//! Evaluation scenes are never corrected: eval refuses the option on a scene the bundle was not
//! trained on.

use std::path::Path;

use anyhow::{Context, Result, bail};
use sadp_core::{Action, FrameSource, Observation, Plan, Subgoal};
use sadp_executor::{ExecutorConfig, execute_from};
use sadp_robot::{DemoScene, RobotError, SuccessJudge};

use crate::rollout::{Drive, Rollout};

/// Who takes over a stalled rollout (`eval --take-over`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub(crate) enum TakeOverArg {
    /// The scripted executor from the state the policy left (the stand-in for a person).
    Scripted,
}

/// Counts the steps the active subgoal has lasted.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Stall {
    after: u32,
    subgoal: usize,
    steps: u32,
}

impl Stall {
    /// A stall is `after` steps on one subgoal.
    pub(crate) fn new(after: u32) -> Self {
        Self {
            after: after.max(1),
            subgoal: 0,
            steps: 0,
        }
    }

    /// One step on `subgoal`; true once it has lasted `after` steps.
    pub(crate) fn step(&mut self, subgoal: usize) -> bool {
        if subgoal != self.subgoal {
            (self.subgoal, self.steps) = (subgoal, 0);
        }
        self.steps += 1;
        self.steps >= self.after
    }
}

/// Refuses a robot whose scene the scripted operator cannot see (a real arm, sadp-ursim).
pub(crate) fn check_scene(rollout: &Rollout) -> Result<()> {
    if rollout.privileged_scene().is_none() {
        bail!(
            "--take-over scripted needs the simulator's privileged scene (object poses); this robot has none (--robot sim)"
        );
    }
    Ok(())
}

/// What the scripted operator did.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Takeover {
    /// The rollout step after which it took over, and the subgoal it started from.
    pub(crate) after_step: u32,
    pub(crate) from: usize,
    /// The subgoal of each step it drove (the labels of the corrected frames).
    pub(crate) subgoals: Vec<u32>,
    /// Subgoals complete in order once it stopped (`from` + the segments it finished).
    pub(crate) completed: usize,
    /// Why the executor stopped early, if it did.
    pub(crate) failure: Option<String>,
}

/// Takes the arm from the policy at subgoal `from` (the first the judge has not seen complete),
/// holding `held`, and finishes `plan` with the scripted executor; every step goes through the
/// rollout (limits, recording) as the operator's.
pub(crate) fn take_over(
    rollout: &mut Rollout,
    plan: &Plan,
    from: usize,
    held: Option<&str>,
    seed: u64,
) -> Result<Takeover> {
    check_scene(rollout)?;
    let after_step = rollout.step_count();
    rollout.set_operator(true)?;
    rollout.operator_event(&format!(
        "scripted operator (the stand-in for a person) takes over at subgoal {from} ({:?})",
        plan.subgoals[from].text
    ));
    let mut scene = OperatorScene {
        rollout,
        subgoals: Vec::new(),
        current: from,
        error: None,
    };
    let config = ExecutorConfig {
        seed,
        ..ExecutorConfig::default()
    };
    let demo = execute_from(&mut scene, plan, from, held, &config);
    let OperatorScene {
        subgoals, error, ..
    } = scene;
    if let Some(err) = error {
        return Err(err);
    }
    let demo = demo.map_err(|e| anyhow::anyhow!("the scripted operator: {e}"))?;
    Ok(Takeover {
        after_step,
        from,
        subgoals,
        completed: from + demo.segment_ends.len(),
        failure: demo.failure,
    })
}

/// The scene the executor drives while the operator has the arm: observations from the robot,
/// each action one recorded rollout step (`source` teleop), geometry from the robot's privileged
/// scene, the subgoal marks on the rollout's switcher.
struct OperatorScene<'a> {
    rollout: &'a mut Rollout,
    subgoals: Vec<u32>,
    /// The subgoal the executor is on (each applied step is labelled with it).
    current: usize,
    /// A rollout error (not a scene refusal) that stopped the executor.
    error: Option<anyhow::Error>,
}

impl OperatorScene<'_> {
    fn geometry(&self) -> &dyn DemoScene {
        // Checked before the takeover starts; a robot does not lose its scene.
        self.rollout
            .privileged_scene()
            .expect("the privileged scene was checked before the takeover")
    }
}

impl SuccessJudge for OperatorScene<'_> {
    fn task_success(&mut self) -> Result<Option<bool>, RobotError> {
        self.rollout
            .judge_task()
            .map_err(|e| RobotError::Other(format!("{e:#}")))
    }
}

impl DemoScene for OperatorScene<'_> {
    fn observe(&mut self) -> Result<Observation, String> {
        self.rollout.observe_now().map_err(|e| format!("{e:#}"))
    }

    fn apply(&mut self, action: &Action) -> Result<(), String> {
        let step = self.rollout.step(Drive::Manual {
            action: *action,
            source: FrameSource::Teleop,
        });
        match step {
            Ok(_) => {
                self.subgoals.push(self.current as u32);
                Ok(())
            }
            Err(e) => {
                let line = format!("{e:#}");
                self.error = Some(e);
                Err(line)
            }
        }
    }

    fn object_aabb(&self, name: &str) -> Option<([f64; 3], [f64; 3])> {
        self.geometry().object_aabb(name)
    }

    fn drop_point(&self, name: &str) -> Option<[f64; 3]> {
        self.geometry().drop_point(name)
    }

    fn drawer_opening(&self) -> Option<f64> {
        self.geometry().drawer_opening()
    }

    fn primitive_complete(&self, subgoal: &Subgoal) -> bool {
        self.geometry().primitive_complete(subgoal)
    }

    fn begin_subgoal(&mut self, index: usize) {
        // The rollout's switcher follows the executor: each later subgoal ends the one before
        // on the last recorded frame, as `m` does in teleop.
        while self.rollout.subgoal() < index && !self.rollout.is_done() {
            if self.rollout.mark_subgoal_end().is_err() {
                break;
            }
        }
        self.current = index;
    }
}

/// The line eval prints under its table when the scripted operator corrected rollouts: their
/// success is the operator's, not the policy's.
pub(crate) fn corrected_line(task: &str, takeovers: usize, episodes: usize) -> Option<String> {
    (takeovers > 0).then(|| {
        format!(
            "{task}: the scripted operator took over {takeovers} of {episodes} rollouts (their success is the operator's, not the policy's; training-side scenes)"
        )
    })
}

/// The subgoal the scripted operator starts from: the first whose end the judge has not seen
/// (`reached`), or the rollout's active one if that is earlier (the last subgoal at most).
pub(crate) fn start_subgoal(reached: usize, active: usize, plan: &Plan) -> usize {
    reached
        .min(active)
        .min(plan.subgoals.len().saturating_sub(1))
}

/// Corrects the rollout: the scripted operator takes over from [`start_subgoal`] and finishes
/// the plan. `subgoals` (one per recorded frame, the labels eval registers) gets the operator's
/// frames; where the policy's switching ran ahead of the scene, its frames are relabelled to the
/// subgoal the scene was still on (the correction shows what that subgoal needed). `reached`
/// becomes the subgoals complete after it.
pub(crate) fn correct(
    rollout: &mut Rollout,
    plan: &Plan,
    reached: &mut usize,
    subgoals: &mut Vec<u32>,
    seed: u64,
) -> Result<Takeover> {
    let from = start_subgoal(*reached, rollout.subgoal(), plan);
    for s in subgoals.iter_mut() {
        *s = (*s).min(from as u32);
    }
    let t = take_over(rollout, plan, from, held_at(plan, from), seed)?;
    subgoals.extend(&t.subgoals);
    *reached = (*reached).max(t.completed);
    Ok(t)
}

/// The object the gripper holds at subgoal `from` of `plan` (the target of the last grasp not yet
/// released), as the executor tracks it.
pub(crate) fn held_at(plan: &Plan, from: usize) -> Option<&str> {
    let mut held = None;
    for s in &plan.subgoals[..from] {
        match s.primitive {
            sadp_core::Primitive::Grasp => held = Some(s.target.as_str()),
            sadp_core::Primitive::Release => held = None,
            _ => {}
        }
    }
    held
}

/// The review of a rollout recorded under `--take-over`: a correction that succeeded is accepted;
/// a rollout the policy finished alone is rejected for training (nothing to correct: HG-DAgger
/// aggregates the operator's data, not the policy's own), and so is one that still failed — a
/// queue of the store's accepted episodes holds the corrections only.
pub(crate) fn review(
    store: &sadp_sessions::Store,
    path: &Path,
    success: bool,
    correction: Option<&Takeover>,
) -> Result<()> {
    let Some(ep) = store
        .episode_by_path(path)
        .with_context(|| format!("finding {} in the store", path.display()))?
    else {
        return Ok(());
    };
    let (state, note) = match (success, correction) {
        (true, Some(t)) => (
            sadp_sessions::ReviewState::Accepted,
            format!(
                "scripted operator took over after step {} at subgoal {}",
                t.after_step, t.from
            ),
        ),
        (true, None) => (
            sadp_sessions::ReviewState::Rejected,
            "the policy succeeded alone: nothing to correct (only corrections are trained on)"
                .to_owned(),
        ),
        (false, Some(t)) => (
            sadp_sessions::ReviewState::Rejected,
            format!(
                "failed after the scripted operator took over at subgoal {}: {}",
                t.from,
                t.failure
                    .as_deref()
                    .unwrap_or("the task predicate is false")
            ),
        ),
        (false, None) => (
            sadp_sessions::ReviewState::Rejected,
            "failed, not corrected".to_owned(),
        ),
    };
    store
        .set_review(ep.id, state, "scripted-operator", &note)
        .with_context(|| format!("reviewing {}", path.display()))?;
    Ok(())
}

/// Under `--take-over`, the scenes left out as not training-side: one line with the first reason
/// and the count; an error when no scene of the run was training-side.
pub(crate) fn no_training_scene(skipped: &[String], total: usize) -> Result<()> {
    let Some(first) = skipped.first() else {
        return Ok(());
    };
    if skipped.len() == total {
        bail!("{first}; every scene of this run was left out");
    }
    println!(
        "--take-over: {} of {total} scenes left out, not run (the first: {first})",
        skipped.len()
    );
    Ok(())
}

/// Refuses a scripted takeover on a scene the bundle was not trained on (evaluation scenes are
/// never corrected).
pub(crate) fn check_training_side(
    task: &str,
    trained: Option<&[(u64, u64)]>,
    scene: u64,
) -> Result<()> {
    let Some(trained) = trained else {
        // A bundle that does not record its scenes: eval seed 0's, the scenes `generate --seed 0`
        // records as demonstrations (as eval's warning assumes), are its training side.
        if scene < 100_000 {
            return Ok(());
        }
        bail!(
            "--take-over scripted corrects training-side scenes only: the bundle does not record the scenes it was trained on, so only eval seed 0's (generate --seed 0's demonstrations) count, not {task} scene {scene}"
        );
    };
    if !super::eval_scenes::is_trained_scene(trained, scene) {
        bail!(
            "--take-over scripted corrects training-side scenes only: {task} scene {scene} is not one the bundle was trained on (use --seeds whose scenes are its demonstrations', e.g. --seeds 0)"
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_stall_is_counted_per_subgoal() {
        let mut s = Stall::new(3);
        assert!(!s.step(0) && !s.step(0));
        assert!(s.step(0), "three steps on subgoal 0");
        assert!(!s.step(1), "a new subgoal starts the count again");
        assert!(!s.step(1) && s.step(1));
    }

    #[test]
    fn the_held_object_follows_grasps_and_releases() {
        let plan = sadp_planner::plan_for_task(
            sadp_core::TaskId::PutItemInDrawer,
            sadp_core::TaskId::PutItemInDrawer.instruction(),
        )
        .expect("the built-in plan");
        assert_eq!(held_at(&plan, 0), None);
        assert_eq!(held_at(&plan, 1), Some("handle"));
        assert_eq!(held_at(&plan, 3), None, "let go of the handle");
        assert_eq!(held_at(&plan, 4), Some("item"));
        assert_eq!(start_subgoal(2, 2, &plan), 2);
        assert_eq!(
            start_subgoal(1, 3, &plan),
            1,
            "the switcher ran ahead of the scene"
        );
        assert_eq!(start_subgoal(9, 9, &plan), plan.subgoals.len() - 1);
    }

    #[test]
    fn evaluation_scenes_are_never_corrected() {
        let trained = [(0u64, 2u64)];
        assert!(check_training_side("t", Some(&trained), 1).is_ok());
        let err =
            check_training_side("t", Some(&trained), 700000).expect_err("an evaluation scene");
        assert!(
            err.to_string().contains("training-side scenes only"),
            "{err}"
        );
        assert!(
            check_training_side("t", None, 3).is_ok(),
            "eval seed 0 without a record"
        );
        assert!(check_training_side("t", None, 100_000).is_err());
    }
}
