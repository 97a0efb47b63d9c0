//! The loaded policy as the rollout loop uses it: a `sadp_policy::Policy` (the ONNX bundle with
//! its text encoder) plus the texts of the current plan.

use std::path::Path;
use std::sync::Arc;

use anyhow::{Context, Result, bail};

use sadp_core::{Action as RobotAction, Observation, Plan, PolicyRef, TextEncoder};
use sadp_policy::{LoadOptions, OnnxPolicy, OnnxTextEncoder, Policy, RobotSpec, SwitchMode};

/// Where the text encoder lives (made by `make setup`).
pub(crate) const TEXT_ENCODER_DIR: &str = "models/text-encoder";

/// A policy bundle ready to run.
pub(crate) struct PolicyRunner {
    policy: Box<dyn Policy>,
    task: String,
    subgoals: Vec<String>,
    episode: u64,
}

impl PolicyRunner {
    /// Wraps a loaded policy.
    pub(crate) fn new(policy: Box<dyn Policy>) -> Self {
        Self {
            policy,
            task: String::new(),
            subgoals: Vec::new(),
            episode: 0,
        }
    }

    /// Starts an episode of `plan`: reseeds the policy's noise and keeps the plan's texts.
    pub(crate) fn begin(&mut self, plan: &Plan) -> Result<()> {
        self.task = plan.instruction.clone();
        self.subgoals = plan.texts();
        self.policy.reset(self.episode);
        self.episode += 1;
        Ok(())
    }

    /// One policy step on the history (oldest first) for the active subgoal: the first action of
    /// the chunk and p_t.
    pub(crate) fn infer(
        &mut self,
        history: &[Observation],
        subgoal: usize,
    ) -> Result<(RobotAction, Option<f32>)> {
        let text = self
            .subgoals
            .get(subgoal)
            .with_context(|| format!("subgoal {subgoal} is not in the plan"))?;
        let out = self.policy.step(history, &self.task, text, subgoal)?;
        let first = out
            .actions
            .first()
            .copied()
            .context("the policy returned an empty action chunk")?;
        Ok((first, out.p_t))
    }

    /// How the switcher decides for this bundle (predicted for variants with a head).
    pub(crate) fn switch_mode(&self, tau: f32) -> SwitchMode {
        SwitchMode::for_variant(self.policy.info().variant, tau)
    }

    /// The bundle's tau (policy.json).
    pub(crate) fn tau(&self) -> f32 {
        self.policy.info().tau
    }

    /// Bundle id and hash for the episode metadata.
    pub(crate) fn policy_ref(&self) -> PolicyRef {
        self.policy.info().policy_ref()
    }

    /// One line for the rollout pane.
    pub(crate) fn describe(&self) -> String {
        let i = self.policy.info();
        format!("{} ({}, tau {:.2})", i.bundle_id, i.variant.name(), i.tau)
    }
}

/// Loads the bundle in `dir` for a robot of `robot_kind`; the error says why none is loaded.
pub(crate) fn load(dir: &Path, robot_kind: &str) -> Result<PolicyRunner> {
    if !dir.join("policy.json").exists() {
        bail!(
            "no policy bundle at {} (policy.json missing): train one, or drive by teleop / scripted steps",
            dir.display()
        );
    }
    let encoder = OnnxTextEncoder::load(Path::new(TEXT_ENCODER_DIR), None).with_context(|| {
        format!("loading the text encoder from {TEXT_ENCODER_DIR} (make setup exports it)")
    })?;
    let encoder: Arc<dyn TextEncoder> = Arc::new(encoder);
    // The kinematic stand-in has the UR5e's layout and kinematics.
    let kind = if robot_kind == "kinematic" {
        "ur5e"
    } else {
        robot_kind
    };
    let policy = OnnxPolicy::load(
        dir,
        &RobotSpec::new(kind),
        Some(encoder),
        &LoadOptions::default(),
    )
    .with_context(|| format!("policy bundle {} refused", dir.display()))?;
    Ok(PolicyRunner::new(Box::new(policy)))
}
