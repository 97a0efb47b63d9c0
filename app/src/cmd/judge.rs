//! What judges an evaluation rollout (`sadp-tui eval`): the rollout robot's own
//! [`SuccessJudge`] (`Robot::success_judge`: the simulator's predicates, or `sadp-ursim --scene`'s
//! over its control channel), for the verdict, the oracle switch and the progress table, and the
//! oracle's switch rule.

use anyhow::{Context, Result, bail};

use sadp_core::{Action as RobotAction, FrameSource, Subgoal};
use sadp_robot::SuccessJudge;

use crate::robots::RobotKind;
use crate::rollout::{Drive, Rollout};

/// The robot eval drives, from the one robot factory (behind its limits); a backend no judge
/// sees is refused in one line before anything connects.
pub(crate) fn open_judged(kind: RobotKind) -> Result<Box<dyn sadp_robot::Robot>> {
    if kind == RobotKind::Kinematic {
        bail!(
            "robot {:?} has no success predicate: eval runs on the simulator (--robot sim) \
             or on sadp-ursim --scene (--robot ur5e)",
            kind.name()
        );
    }
    let backend =
        crate::robots::connect(kind).with_context(|| format!("--robot {}", kind.name()))?;
    Ok(backend.robot)
}

/// The rollout robot's judge; one line where its robot has none (a UR5e whose target points
/// are not sadp-ursim's scene).
pub(crate) fn judge(rollout: &mut Rollout) -> Result<&mut dyn SuccessJudge> {
    rollout.judge().context(
        "no judge sees this robot's scene: eval --robot ur5e runs against sadp-ursim --scene \
         TASK with SADP_UR_POINTS=ursim",
    )
}

/// The judge's verdict on the whole task; a judge that cannot tell is an error that says why.
pub(crate) fn task_succeeded(judge: &mut dyn SuccessJudge) -> Result<bool> {
    judge.task_success()?.with_context(
        || "the controller cannot judge task success: run sadp-ursim with --scene TASK",
    )
}

/// Whether `subgoal`'s predicate holds now, as the judge sees it.
pub(crate) fn subgoal_complete(judge: &mut dyn SuccessJudge, subgoal: &Subgoal) -> Result<bool> {
    judge
        .subgoal_complete(subgoal)?
        .with_context(|| format!("the judge cannot tell whether {:?} holds", subgoal.text))
}

/// The scene's gripper opening now, as the judge sees it.
pub(crate) fn gripper_opening(judge: &mut dyn SuccessJudge) -> Result<f64> {
    judge
        .gripper_opening()?
        .context("the judge cannot read the scene's gripper")
}

/// Advances `reached` (subgoals whose predicate held, in plan order) as far as the judge allows.
pub(crate) fn advance(
    judge: &mut dyn SuccessJudge,
    subgoals: &[Subgoal],
    reached: &mut usize,
) -> Result<()> {
    while let Some(sg) = subgoals.get(*reached)
        && subgoal_complete(judge, sg)?
    {
        *reached += 1;
    }
    Ok(())
}

/// A commanded TCP step shorter than this counts as the arm at rest (m). The scripted
/// demonstrations move 1.5–2.4 cm per step and dwell (≈ 0) on each waypoint.
pub(crate) const ORACLE_REST_M: f64 = 0.002;
/// A change of the gripper's opening (0 … 1) smaller than this over one step counts as the
/// fingers at rest (they open or close ~0.4 per step and stop on a held object).
pub(crate) const ORACLE_REST_GRIPPER: f64 = 0.01;
/// Steps a completion predicate may hold with the arm still moving before the oracle switches
/// (5 was too few: ToyInBoxClose 5 % oracle, 60 % with 20; a demonstration always ends at rest).
pub(crate) const ORACLE_MAX_WAIT: u32 = 20;

/// The oracle's switch rule. A demonstration's segment ends when its scripted motion is done
/// *and* the subgoal's predicate holds (executor/src/run.rs), and the predicates are looser than
/// the motions (an approach holds 6 cm from its target, a push as soon as the block touches the
/// target zone): switching the moment a predicate holds cuts the motion short (ToyInBoxClose's
/// lid push then never starts from behind the lid). So the oracle switches once the predicate
/// holds and the arm has come to rest — the commanded TCP moved less than [`ORACLE_REST_M`]
/// and the gripper's opening changed less than [`ORACLE_REST_GRIPPER`] over the last step — or
/// the predicate has held for [`ORACLE_MAX_WAIT`] steps. The scripted motion of a grasp or a
/// release is done only after its gripper dwell, so a demonstration's segment ends on the first
/// frame that sees the fingers settled: "let go" holds as soon as the opening passes 0.5, and
/// switching there (TCP at rest, fingers still opening) started the next subgoal one frame
/// earlier than any demonstration does (PutItemInDrawer's item grasp then missed). And the rest
/// must be seen within the subgoal, as a demonstration's segment ends on its own motion: the
/// steps compared are both of the active subgoal (MeatOffGrill's "carry the meat away" holds as
/// soon as the lift ends 10 cm above the grill, and the lift's rest ended it after one frame).
#[derive(Debug, Default)]
pub(crate) struct OracleSwitch {
    held: u32,
    last: Option<([f64; 3], f64)>,
}

impl OracleSwitch {
    /// Called before every step with whether the active subgoal's predicate holds, the last
    /// commanded TCP position and the gripper's opening now; true when the oracle switches now.
    pub(crate) fn update(&mut self, holds: bool, tcp: Option<[f64; 3]>, gripper: f64) -> bool {
        let now = tcp.map(|p| (p, gripper));
        let rest = match (self.last, now) {
            (Some((a, ga)), Some((b, gb))) => {
                let moved =
                    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt();
                moved < ORACLE_REST_M && (ga - gb).abs() < ORACLE_REST_GRIPPER
            }
            _ => false,
        };
        self.last = now;
        if !holds {
            self.held = 0;
            return false;
        }
        self.held += 1;
        let switch = rest || self.held >= ORACLE_MAX_WAIT;
        if switch {
            // The next subgoal's rest must be its own: the arm resting at the end of this one
            // does not end the next (a retreat whose predicate already holds would end at once).
            self.held = 0;
            self.last = None;
        }
        switch
    }
}

/// Steps the scene may settle after the plan finished before success is judged: the scripted
/// executor's, one definition.
pub(crate) use sadp_executor::SETTLE_STEPS;

/// What drives an evaluation step. Until the plan finishes, the policy. When it finishes before
/// the step limit, the scene settles (a dropped object lands) with the arm holding its last
/// command, as a demonstration's last segment waits for the task predicate: hold steps until the
/// task is achieved or [`SETTLE_STEPS`] have run. Judging at once lost PutRubbishInBin's oracle
/// episodes while the released rubbish was still falling (0 % → 80 %).
#[derive(Debug, Default)]
pub(crate) struct Settle {
    last: Option<[f32; 8]>,
    steps: u32,
}

impl Settle {
    /// The drive of the next step, or None when the episode ends here. `achieved` is asked only
    /// once the plan is done.
    pub(crate) fn next(
        &mut self,
        plan_done: bool,
        achieved: impl FnOnce() -> Result<bool>,
    ) -> Result<Option<Drive>> {
        if !plan_done {
            return Ok(Some(Drive::Policy));
        }
        let Some(last) = self.last else {
            return Ok(None);
        };
        if self.steps >= SETTLE_STEPS || achieved()? {
            return Ok(None);
        }
        self.steps += 1;
        let action =
            RobotAction::from_slice(&last.map(f64::from)).context("the last action as a hold")?;
        Ok(Some(Drive::Manual {
            action,
            source: FrameSource::Script,
        }))
    }

    /// The action a step commanded (`StepReport::action`).
    pub(crate) fn stepped(&mut self, action: [f32; 8]) {
        self.last = Some(action);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_finished_plan_holds_the_last_command_until_the_task_is_achieved_or_the_settle_ends() {
        let mut s = Settle::default();
        let never = || -> Result<bool> { panic!("asked before the plan is done") };
        // Before the plan is done: the policy, and the task is not asked.
        assert!(matches!(s.next(false, never).unwrap(), Some(Drive::Policy)));
        // Done before any step: nothing to hold, the episode ends.
        assert!(s.next(true, || Ok(false)).unwrap().is_none());
        let a = [0.4, 0.1, 0.2, 1.0, 0.0, 0.0, 0.0, 1.0];
        s.stepped(a);
        // Done, not achieved: hold steps of exactly the last command, SETTLE_STEPS of them.
        for k in 0..SETTLE_STEPS {
            match s.next(true, || Ok(false)).unwrap() {
                Some(Drive::Manual { action, source }) => {
                    assert_eq!(source, FrameSource::Script);
                    assert_eq!(action.to_array().map(|v| v as f32), a, "step {k}");
                }
                other => panic!("step {k}: {other:?}"),
            }
            s.stepped(a);
        }
        assert!(s.next(true, || Ok(false)).unwrap().is_none());
        // Achieved: it ends at once.
        let mut s = Settle::default();
        s.stepped(a);
        assert!(s.next(true, || Ok(true)).unwrap().is_none());
        // A judge that fails is the evaluation's error.
        let mut s = Settle::default();
        s.stepped(a);
        assert!(s.next(true, || anyhow::bail!("no judge")).is_err());
    }

    #[test]
    fn the_oracle_waits_for_the_subgoals_own_rest_of_arm_and_fingers_or_a_long_hold() {
        let mut o = OracleSwitch::default();
        // Predicate false: never, whatever the arm does.
        assert!(!o.update(false, Some([0.0, 0.0, 0.0]), 1.0));
        assert!(!o.update(false, Some([0.0, 0.0, 0.0]), 1.0));
        // Holds while the arm still moves 1 cm per step: waits...
        assert!(!o.update(true, Some([0.01, 0.0, 0.0]), 1.0));
        assert!(!o.update(true, Some([0.02, 0.0, 0.0]), 1.0));
        // ...and switches on the first step at rest.
        assert!(o.update(true, Some([0.0205, 0.0, 0.0]), 1.0));
        // A release: the TCP rests, "let go" holds once the opening passes 0.5, but the fingers
        // are still opening (0.26 → 0.66 → 1.0): the oracle waits for them to settle.
        let mut o = OracleSwitch::default();
        assert!(!o.update(false, Some([0.3, 0.0, 0.1]), 0.26));
        assert!(!o.update(true, Some([0.3, 0.0, 0.1]), 0.66));
        assert!(!o.update(true, Some([0.3, 0.0, 0.1]), 1.0));
        assert!(o.update(true, Some([0.3, 0.0, 0.1]), 1.0));
        // The next subgoal's predicate already holds (a retreat, clear of its target) and the
        // arm rests at the end of the last one: that rest is not the new subgoal's. Its first
        // step moves (2 cm), so it waits for its own rest.
        let mut o = OracleSwitch::default();
        assert!(!o.update(true, Some([0.5, 0.0, 0.3]), 0.6));
        assert!(
            o.update(true, Some([0.5, 0.0, 0.3]), 0.6),
            "the lift ends at rest"
        );
        assert!(
            !o.update(true, Some([0.5, 0.0, 0.3]), 0.6),
            "no rest of its own yet"
        );
        assert!(
            !o.update(true, Some([0.5, -0.02, 0.3]), 0.6),
            "the carry moves"
        );
        assert!(!o.update(true, Some([0.5, -0.04, 0.3]), 0.6));
        assert!(o.update(true, Some([0.5, -0.0405, 0.3]), 0.6), "and rests");
        // A new subgoal: the count starts again; a predicate that holds for ORACLE_MAX_WAIT
        // steps of motion switches on the last of them.
        let mut x = 0.1;
        for k in 1..=ORACLE_MAX_WAIT {
            x += 0.01;
            assert_eq!(
                o.update(true, Some([x, 0.0, 0.0]), 1.0),
                k == ORACLE_MAX_WAIT,
                "step {k}"
            );
        }
        // A predicate that stops holding resets the wait.
        let mut o = OracleSwitch::default();
        assert!(!o.update(true, Some([0.0, 0.0, 0.0]), 1.0));
        assert!(!o.update(false, Some([0.0, 0.0, 0.0]), 1.0));
        assert!(!o.update(true, Some([0.05, 0.0, 0.0]), 1.0));
        // No TCP yet (the first step): only the wait counts.
        let mut o = OracleSwitch::default();
        assert!(!o.update(true, None, 1.0));
    }
}
