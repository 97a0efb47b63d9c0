//! What judges an evaluation rollout (`sadp-tui eval`): a [`SuccessJudge`] that sees the same
//! scene as the rollout's robot (the simulator, or `sadp-ursim --scene` over its control channel),
//! the simulator's subgoal predicates for the oracle switch and the progress table, and the
//! oracle's switch rule.

use std::sync::{Arc, Mutex};

use anyhow::{Context, Result, bail};

use sadp_core::{Action as RobotAction, FrameSource, Observation, Subgoal};
use sadp_robot::{ApplyReport, Robot, RobotError, RobotStatus, SceneSpec, SuccessJudge};
use sadp_sim::SimRobot;
use sadp_ursim::RemoteScenePoints;

use crate::robots::RobotKind;
use crate::rollout::Drive;

/// What judges a rollout: a [`SuccessJudge`] that sees the same scene as the rollout's robot
/// and, for oracle switching, the simulator's primitive-completion predicate and gripper.
pub(crate) trait Judge: SuccessJudge {
    fn subgoal_complete(&mut self, subgoal: &Subgoal) -> Result<bool>;
    /// The gripper's opening now (0 closed … 1 open), for the oracle's rest rule.
    fn gripper_opening(&mut self) -> Result<f64>;
}

/// The judge's verdict on the whole task; a judge that cannot tell is an error that says why.
pub(crate) fn task_succeeded(judge: &mut dyn Judge) -> Result<bool> {
    judge.task_success()?.with_context(
        || "the controller cannot judge task success: run sadp-ursim with --scene TASK",
    )
}

/// A robot for the rollout loop plus the judge that sees the same scene.
pub(crate) fn open_judged(kind: RobotKind) -> Result<(Box<dyn Robot>, Box<dyn Judge>)> {
    match kind {
        RobotKind::Sim => {
            let sim = SharedSim(Arc::new(Mutex::new(crate::robots::sim())));
            Ok((Box::new(sim.clone()), Box::new(sim)))
        }
        // A real arm has no success predicate; `sadp-ursim --scene` judges its embedded world.
        RobotKind::Ur5e => {
            let (cfg, base, _) = crate::wiring::ur5e::from_vars(|k| std::env::var(k).ok())?;
            let control = std::net::SocketAddr::new(cfg.host, base.wrapping_add(6));
            let robot = crate::robots::connect(kind).context("--robot ur5e")?.robot;
            let judge = RemoteScenePoints::new(control, cfg.connect_timeout);
            Ok((robot, Box::new(judge)))
        }
        RobotKind::Kinematic => bail!(
            "robot {:?} has no success predicate: eval runs on the simulator (--robot sim) \
             or on sadp-ursim --scene (--robot ur5e)",
            kind.name()
        ),
    }
}

/// `sadp-ursim --scene`'s embedded simulator judges the task, its subgoals and reads its fingers
/// over the control channel (`complete`, `opening`).
impl Judge for RemoteScenePoints {
    fn subgoal_complete(&mut self, subgoal: &Subgoal) -> Result<bool> {
        Ok(self.primitive_complete(subgoal)?)
    }
    fn gripper_opening(&mut self) -> Result<f64> {
        Ok(RemoteScenePoints::gripper_opening(self)?)
    }
}

/// The simulator shared by the rollout loop (as its `Robot`) and the judge.
#[derive(Clone)]
struct SharedSim(Arc<Mutex<SimRobot>>);

impl SharedSim {
    fn lock(&self) -> std::sync::MutexGuard<'_, SimRobot> {
        self.0.lock().unwrap_or_else(|e| e.into_inner())
    }
}

impl Robot for SharedSim {
    fn kind(&self) -> &str {
        "sim"
    }
    fn reset(&mut self, scene: SceneSpec) -> Result<Observation, RobotError> {
        self.lock().reset(scene)
    }
    fn set_target_objects(&mut self, names: &[String]) -> Result<(), RobotError> {
        self.lock().set_target_objects(names)
    }
    fn observe(&mut self) -> Result<Observation, RobotError> {
        self.lock().observe()
    }
    fn apply(&mut self, action: &RobotAction) -> Result<ApplyReport, RobotError> {
        self.lock().apply(action)
    }
    fn stop(&mut self) -> Result<(), RobotError> {
        self.lock().stop()
    }
    fn status(&self) -> RobotStatus {
        self.lock().status()
    }
    fn gripper_feedback(&self) -> sadp_robot::GripperFeedback {
        self.lock().gripper_feedback()
    }
}

impl SuccessJudge for SharedSim {
    fn task_success(&mut self) -> Result<Option<bool>, RobotError> {
        SuccessJudge::task_success(&mut *self.lock())
    }
}

impl Judge for SharedSim {
    fn subgoal_complete(&mut self, subgoal: &Subgoal) -> Result<bool> {
        Ok(self.lock().primitive_complete(subgoal))
    }
    fn gripper_opening(&mut self) -> Result<f64> {
        Ok(self.lock().gripper_opening())
    }
}

/// Advances `reached` (subgoals whose predicate held, in plan order) as far as the judge allows.
pub(crate) fn advance(
    judge: &mut dyn Judge,
    subgoals: &[Subgoal],
    reached: &mut usize,
) -> Result<()> {
    while let Some(sg) = subgoals.get(*reached)
        && judge.subgoal_complete(sg)?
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

/// Steps the scene may settle after the plan finished before success is judged (the scripted
/// executor's SETTLE_STEPS).
pub(crate) const SETTLE_STEPS: u32 = 15;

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
