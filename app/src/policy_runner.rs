//! The loaded policy as the rollout loop uses it: a `sadp_policy::Policy` (the ONNX bundle with
//! its text encoder) plus the texts of the current plan.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use anyhow::{Context, Result, bail};

use sadp_core::{Action as RobotAction, Observation, Plan, PolicyRef, TextEncoder};
use sadp_policy::{LoadOptions, OnnxPolicy, OnnxTextEncoder, Policy, RobotSpec, SwitchMode};

/// The smallest position clamp the step report mentions (0.5 mm).
const REPORTED_CLAMP_M: f64 = 5e-4;
/// The smallest rotation clamp the step report mentions (0.1°).
const REPORTED_CLAMP_RAD: f64 = 0.1 * std::f64::consts::PI / 180.0;

/// Scene objects no plan named before bundles recorded `observes` (2026-12-21): bundles
/// without `observes` never saw their points.
const UNNAMED_BEFORE_OBSERVES: [&str; 1] = ["cabinet"];

/// One policy step as the rollout loop uses it.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct PolicyStep {
    /// The first action of the composed chunk (the commanded step, clamped).
    pub(crate) action: RobotAction,
    pub(crate) p_t: Option<f32>,
    /// What the step limit shortened (e.g. "policy step clamped to 36 mm (asked 52 mm)").
    pub(crate) clamped: Vec<String>,
}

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

    /// The objects whose points the bundle is given for `plan`: those it was trained on
    /// (`PolicyInfo::objects_for`: the plan's, or the part of them it observed when that part
    /// holds every subgoal's target), refused in one line otherwise. A bundle that does not say
    /// what it observed was trained before the drawer tasks named their cabinet: it is given the
    /// plan's objects without [`UNNAMED_BEFORE_OBSERVES`].
    pub(crate) fn target_objects(&self, plan: &Plan) -> Result<Vec<String>> {
        let targets: Vec<String> = plan.subgoals.iter().map(|s| s.target.clone()).collect();
        match self.policy.info().objects_for(&plan.objects, &targets) {
            Some(objects) => objects.map_err(anyhow::Error::msg),
            None => Ok(plan
                .objects
                .iter()
                .filter(|o| !UNNAMED_BEFORE_OBSERVES.contains(&o.as_str()))
                .cloned()
                .collect()),
        }
    }

    /// The scene seeds of `task` the bundle was trained on (`PolicyInfo::trained_scenes`).
    pub(crate) fn trained_scenes(&self, task: sadp_core::TaskId) -> Option<&[(u64, u64)]> {
        self.policy.info().trained_scenes(task.name())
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
    /// the composed chunk, p_t and what the step limit clamped.
    pub(crate) fn infer(&mut self, history: &[Observation], subgoal: usize) -> Result<PolicyStep> {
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
        let s = out.first_step;
        let mut clamped = Vec::new();
        // Only clamps that change the command noticeably are reported (a bundle whose
        // demonstrations never turn has a rotation limit of ~0, and every step's sampling noise
        // of 1e-6 rad is clamped away).
        if s.position_clamped && s.requested_m - s.commanded_m >= REPORTED_CLAMP_M {
            clamped.push(format!(
                "policy step clamped to {:.0} mm (asked {:.0} mm)",
                s.commanded_m * 1e3,
                s.requested_m * 1e3
            ));
        }
        if s.rotation_clamped && s.requested_rad - s.commanded_rad >= REPORTED_CLAMP_RAD {
            clamped.push(format!(
                "policy rotation clamped to {:.1}° (asked {:.1}°)",
                s.commanded_rad.to_degrees(),
                s.requested_rad.to_degrees()
            ));
        }
        Ok(PolicyStep {
            action: first,
            p_t: out.p_t,
            clamped,
        })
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

    /// The folder the bundle was loaded from.
    pub(crate) fn bundle_dir(&self) -> PathBuf {
        self.policy.info().bundle_dir.clone()
    }

    /// One line for the rollout pane.
    pub(crate) fn describe(&self) -> String {
        let i = self.policy.info();
        format!(
            "{} ({}, {} actions, tau {:.2})",
            i.bundle_id,
            i.variant.name(),
            i.action_space.kind.name(),
            i.tau
        )
    }
}

/// Loads the bundle in `dir` for a robot of `robot_kind` whose gripper reports `gripper` (a
/// bundle trained on another gripper feedback is refused); the error says why none is loaded.
pub(crate) fn load(
    dir: &Path,
    robot_kind: &str,
    gripper: sadp_robot::GripperFeedback,
) -> Result<PolicyRunner> {
    if !dir.join("policy.json").exists() {
        bail!(
            "no policy bundle at {} (policy.json missing): pass another --policy, or --no-policy for scripted steps",
            dir.display()
        );
    }
    let assets = crate::assets::current();
    let encoder_dir = assets.text_encoder()?;
    let ort = assets.ort_dylib();
    let encoder = OnnxTextEncoder::load(&encoder_dir, ort.as_deref()).with_context(|| {
        format!(
            "loading the text encoder from {} (make setup exports it)",
            encoder_dir.display()
        )
    })?;
    let encoder: Arc<dyn TextEncoder> = Arc::new(encoder);
    // The kinematic stand-in has the UR5e's layout and kinematics.
    let kind = if robot_kind == "kinematic" {
        "ur5e"
    } else {
        robot_kind
    };
    let mut options = LoadOptions::default();
    if let Some(ort) = ort {
        options = options.with_ort_dylib(ort);
    }
    let robot = RobotSpec::new(kind).with_gripper(gripper.name());
    let policy = OnnxPolicy::load(dir, &robot, Some(encoder), &options)
        .with_context(|| format!("policy bundle {} refused", dir.display()))?;
    Ok(PolicyRunner::new(Box::new(policy)))
}
