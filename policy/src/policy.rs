//! The `Policy` trait the rollout worker calls once per control step, and what a step returns.

use std::path::PathBuf;
use std::time::Duration;

use sadp_core::{Action, Observation, PolicyRef};

use crate::{ActionSpace, EncoderSpec, FirstStep, PolicyError, Variant};

/// Where a step's time went (wall clock, this thread).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
#[non_exhaustive]
pub struct StepTimings {
    /// Farthest point sampling of the history's clouds (cached clouds cost nothing).
    pub fps: Duration,
    /// Text embeddings (zero when cached).
    pub text: Duration,
    /// `encoder.onnx` (observation encoder + continuation head).
    pub encoder: Duration,
    /// The DDIM loop: all denoiser calls and steps.
    pub denoise: Duration,
    /// The whole step.
    pub total: Duration,
}

/// The result of one control step.
#[derive(Debug, Clone, Default, PartialEq)]
#[non_exhaustive]
pub struct PolicyOutput {
    /// The action chunk composed to absolute TCP targets (H actions, the first is executed;
    /// [`crate::compose_chunk`]): the commanded step clamped, quaternions normalised in the
    /// tool-down hemisphere, gripper clamped to [0, 1].
    pub actions: Vec<Action>,
    /// The chunk as the network gave it (un-normalised, H × A values, row-major; relative rows
    /// for a relative bundle).
    pub chunk: Vec<f32>,
    /// The commanded step (row 0 against the observed TCP) before and after the clamp.
    pub first_step: FirstStep,
    /// The continuation score p_t (None for variants without a head).
    pub p_t: Option<f32>,
    pub timings: StepTimings,
}

/// What the recorder and the TUI show about the loaded policy.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub struct PolicyInfo {
    pub variant: Variant,
    /// Switching threshold from `policy.json` (0.2 by default).
    pub tau: f32,
    pub n_obs: usize,
    pub horizon: usize,
    pub n_points: usize,
    pub proprio_dim: usize,
    /// Values per row of the network's chunk (8 absolute, 7 relative).
    pub action_dim: usize,
    /// What the network predicts and the commanded step's limit.
    pub action_space: ActionSpace,
    pub text_encoder: EncoderSpec,
    /// Bundle id: `policy.json` `id`, or the folder name.
    pub bundle_id: String,
    /// SHA-256 (hex) over policy.json, encoder.onnx and denoiser.onnx.
    pub bundle_hash: String,
    pub bundle_dir: PathBuf,
    /// The objects whose points it was trained on, per task (None: the bundle does not say).
    pub observes: Option<crate::manifest::Observes>,
    /// The scene seeds of its training episodes, per task (None: the bundle does not say).
    pub trained_scenes: Option<crate::manifest::TrainedScenes>,
}

impl PolicyInfo {
    /// The episode metadata's `policy` field.
    pub fn policy_ref(&self) -> PolicyRef {
        PolicyRef {
            id: self.bundle_id.clone(),
            hash: self.bundle_hash.clone(),
        }
    }

    /// The scene seeds of `task` it was trained on, as inclusive ranges (empty: no episode of
    /// that task); None for a bundle that does not say (trained before they were recorded).
    pub fn trained_scenes(&self, task: &str) -> Option<&[(u64, u64)]> {
        crate::manifest::scenes_of(self.trained_scenes.as_ref(), task)
    }

    /// The objects whose points the bundle is given for a plan of `objects` whose subgoals act on
    /// `targets` (`manifest::observed_objects`), refused in one line when it was never trained
    /// to observe them: the target points would hold objects it never saw (or miss ones it relies
    /// on). A bundle that does not say what it observed (trained before 2026-12-21): None.
    pub fn objects_for(
        &self,
        objects: &[String],
        targets: &[String],
    ) -> Option<Result<Vec<String>, String>> {
        let observes = self.observes.as_ref()?;
        Some(crate::manifest::observed_objects(
            observes,
            &self.bundle_id,
            objects,
            targets,
        ))
    }
}

/// A visuomotor policy: history of observations + task and subgoal → action chunk (+ p_t).
/// Implementations are `Send` so a rollout worker thread can own one.
pub trait Policy: Send {
    /// One control step into `out` (its buffers are reused: no allocation in steady state).
    /// `history` is oldest first; fewer than N_obs observations are edge-padded with the oldest.
    fn step_into(
        &mut self,
        history: &[Observation],
        task: &str,
        subgoal: &str,
        subgoal_index: usize,
        out: &mut PolicyOutput,
    ) -> Result<(), PolicyError>;

    /// One control step, returning a fresh [`PolicyOutput`].
    fn step(
        &mut self,
        history: &[Observation],
        task: &str,
        subgoal: &str,
        subgoal_index: usize,
    ) -> Result<PolicyOutput, PolicyError> {
        let mut out = PolicyOutput::default();
        self.step_into(history, task, subgoal, subgoal_index, &mut out)?;
        Ok(out)
    }

    /// Starts a new episode: reseeds the DDIM noise and forgets cached point clouds.
    fn reset(&mut self, seed: u64);

    /// Variant, tau, dims, bundle id and hash.
    fn info(&self) -> &PolicyInfo;
}
