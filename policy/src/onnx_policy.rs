//! `OnnxPolicy`: a policy bundle on ONNX Runtime. One step: history → FPS + normalise →
//! `encoder.onnx` (cond, FiLM, p_t) → DDIM over `denoiser.onnx` from seeded noise →
//! un-normalised action chunk → composed with the observed TCP into absolute actions. Buffers
//! and the graphs' tensors are allocated at load and reused: after warm-up a step allocates
//! nothing ([`crate::graphs`]).

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use sadp_core::{Observation, TextEncoder};

use crate::bundle::load_bundle;
use crate::graphs::{EncoderFeeds, Graphs};
use crate::policy::{Policy, PolicyInfo, PolicyOutput, StepTimings};
use crate::preprocess::Preprocessor;
use crate::runtime::SessionOptions;
use crate::{
    Ddim, EncoderSpec, GaussianNoise, Manifest, PolicyError, RobotSpec, SubgoalInput, compose_chunk,
};

/// How a bundle is loaded.
#[derive(Debug, Clone, Default)]
#[non_exhaustive]
pub struct LoadOptions {
    /// `libonnxruntime.so`; `None` uses `ORT_DYLIB_PATH`.
    pub ort_dylib: Option<PathBuf>,
    /// Threads and graph optimisation of both graphs.
    pub session: SessionOptions,
    /// Seed of the DDIM noise until the first [`Policy::reset`].
    pub seed: u64,
}

impl LoadOptions {
    /// Loads `libonnxruntime` from `path` instead of `ORT_DYLIB_PATH`.
    pub fn with_ort_dylib(mut self, path: impl Into<PathBuf>) -> Self {
        self.ort_dylib = Some(path.into());
        self
    }

    /// Session options (threads, graph optimisation).
    pub fn with_session(mut self, session: SessionOptions) -> Self {
        self.session = session;
        self
    }

    /// Seed of the DDIM noise.
    pub fn with_seed(mut self, seed: u64) -> Self {
        self.seed = seed;
        self
    }
}

/// Raw (un-normalised) inputs of one step, already sampled: what the parity fixtures hold.
#[derive(Debug, Clone, Copy)]
pub struct RawInputs<'a> {
    /// [n_obs, n_points, 3], world frame.
    pub points: &'a [f32],
    /// [n_obs, P].
    pub proprio: &'a [f32],
    pub task_emb: &'a [f32],
    pub subgoal_emb: &'a [f32],
    pub subgoal_pos: i64,
}

/// A loaded bundle, ready to step. `Send`: a rollout worker thread may own it.
pub struct OnnxPolicy {
    info: PolicyInfo,
    manifest: Manifest,
    ddim: Ddim,
    graphs: Graphs,
    text: Option<Arc<dyn TextEncoder>>,
    embeddings: HashMap<String, Vec<f32>>,
    noise: GaussianNoise,
    pre: Preprocessor,
    points: Vec<f32>,
    proprio: Vec<f32>,
    task_emb: Vec<f32>,
    subgoal_emb: Vec<f32>,
    subgoal_pos: i64,
    sample: Vec<f32>,
}

impl std::fmt::Debug for OnnxPolicy {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("OnnxPolicy")
            .field("info", &self.info)
            .finish()
    }
}

impl OnnxPolicy {
    /// Loads and validates the bundle in `dir` for `robot`. With `text`, the bundle's text
    /// encoder must be that one (id and dim) and [`Policy::step`] embeds texts with it; without,
    /// only [`OnnxPolicy::infer`] (raw embeddings) works.
    pub fn load(
        dir: &Path,
        robot: &RobotSpec,
        text: Option<Arc<dyn TextEncoder>>,
        options: &LoadOptions,
    ) -> Result<Self, PolicyError> {
        let spec = text.as_ref().map(|t| EncoderSpec::new(t.id(), t.dim()));
        let b = load_bundle(
            dir,
            robot,
            spec.as_ref(),
            options.ort_dylib.as_deref(),
            &options.session,
        )?;
        let json = dir.join("policy.json");
        let m = &b.manifest;
        let ddim = match &m.alphas_cumprod {
            Some(acp) => Ddim::with_alphas_cumprod(m.scheduler.clone(), acp.clone()),
            None => Ddim::new(m.scheduler.clone()),
        }
        .map_err(|e| PolicyError::field(&json, "scheduler", e.to_string()))?;
        if let Some(ts) = &m.timesteps
            && ts.as_slice() != ddim.timesteps()
        {
            return Err(PolicyError::field(
                &json,
                "scheduler.timesteps",
                format!(
                    "{ts:?} differ from the DDIM schedule {:?}",
                    ddim.timesteps()
                ),
            ));
        }
        let bundle_id = m.id.clone().unwrap_or_else(|| {
            dir.canonicalize()
                .ok()
                .and_then(|p| p.file_name().map(|n| n.to_string_lossy().into_owned()))
                .unwrap_or_else(|| dir.display().to_string())
        });
        let info = PolicyInfo {
            variant: m.variant,
            tau: m.tau,
            n_obs: m.n_obs,
            horizon: m.horizon,
            n_points: m.n_points,
            proprio_dim: m.proprio_dim,
            action_dim: m.action_dim,
            action_space: m.action_space,
            text_encoder: m.text_encoder.clone(),
            bundle_id,
            bundle_hash: b.hash.clone(),
            bundle_dir: dir.to_path_buf(),
            observes: m.observes.clone(),
            trained_scenes: m.trained_scenes.clone(),
        };
        let (graphs, m) = Graphs::bind(dir, b, ddim.timesteps())?;
        let e = m.text_encoder.dim;
        let chunk = m.horizon * m.action_dim;
        Ok(Self {
            pre: Preprocessor::new(m.n_obs, m.n_points),
            points: vec![0.0; m.n_obs * m.n_points * 3],
            proprio: vec![0.0; m.n_obs * m.proprio_dim],
            task_emb: vec![0.0; e],
            subgoal_emb: vec![0.0; e],
            subgoal_pos: 0,
            sample: vec![0.0; chunk],
            noise: GaussianNoise::new(options.seed),
            embeddings: HashMap::new(),
            text,
            graphs,
            ddim,
            manifest: m,
            info,
        })
    }

    /// The parsed `policy.json`.
    pub fn manifest(&self) -> &Manifest {
        &self.manifest
    }

    /// The DDIM schedule in use.
    pub fn ddim(&self) -> &Ddim {
        &self.ddim
    }

    /// One step from raw, already-sampled inputs (the parity fixtures' form). `noise` is the
    /// initial DDIM sample [H, A] in normalised space (drawn from the seeded generator when
    /// `None`). Writes the un-normalised chunk [H, A] to `chunk`; returns p_t.
    pub fn infer(
        &mut self,
        inputs: &RawInputs<'_>,
        noise: Option<&[f32]>,
        chunk: &mut [f32],
    ) -> Result<Option<f32>, PolicyError> {
        let m = &self.manifest;
        let want = [
            ("points", inputs.points.len(), self.points.len()),
            ("proprio", inputs.proprio.len(), self.proprio.len()),
            ("task_emb", inputs.task_emb.len(), self.task_emb.len()),
            ("chunk", chunk.len(), self.sample.len()),
        ];
        for (name, got, expected) in want {
            if got != expected {
                return Err(PolicyError::Input(format!(
                    "{name}: {got} values, expected {expected}"
                )));
            }
        }
        if m.variant.subgoal_input() == SubgoalInput::Text
            && inputs.subgoal_emb.len() != self.subgoal_emb.len()
        {
            return Err(PolicyError::Input(format!(
                "subgoal_emb: {} values, expected {}",
                inputs.subgoal_emb.len(),
                self.subgoal_emb.len()
            )));
        }
        self.points.copy_from_slice(inputs.points);
        m.points.normalise(&mut self.points);
        self.proprio.copy_from_slice(inputs.proprio);
        m.proprio.normalise(&mut self.proprio);
        self.task_emb.copy_from_slice(inputs.task_emb);
        if m.variant.subgoal_input() == SubgoalInput::Text {
            self.subgoal_emb.copy_from_slice(inputs.subgoal_emb);
        }
        self.subgoal_pos = inputs.subgoal_pos;
        let p_t = self.encode()?;
        match noise {
            Some(n) if n.len() == self.sample.len() => self.sample.copy_from_slice(n),
            Some(n) => {
                return Err(PolicyError::Input(format!(
                    "noise: {} values, expected {}",
                    n.len(),
                    self.sample.len()
                )));
            }
            None => self.noise.fill(&mut self.sample),
        }
        self.graphs.denoise(&self.ddim, &mut self.sample)?;
        chunk.copy_from_slice(&self.sample);
        self.manifest.action.denormalise(chunk);
        Ok(p_t)
    }

    /// The condition c of the last step (encoder output, batch 1).
    pub fn cond(&self) -> &[f32] {
        self.graphs.cond()
    }

    fn encode(&mut self) -> Result<Option<f32>, PolicyError> {
        self.graphs.encode(&EncoderFeeds {
            points: &self.points,
            proprio: &self.proprio,
            task_emb: &self.task_emb,
            subgoal_emb: &self.subgoal_emb,
            subgoal_pos: self.subgoal_pos,
        })
    }

    /// The embedding of `text`, cached per policy (no allocation for a text seen before).
    fn embedding(&mut self, text: &str, which: Which) -> Result<(), PolicyError> {
        if !self.embeddings.contains_key(text) {
            let enc = self.text.as_ref().ok_or_else(|| {
                PolicyError::Input("no text encoder attached to this policy".into())
            })?;
            let mut v = enc
                .encode(&[text])
                .map_err(|e| PolicyError::Input(e.to_string()))?
                .pop()
                .ok_or_else(|| {
                    PolicyError::Input(format!("text encoder returned nothing for {text:?}"))
                })?;
            if v.len() != self.task_emb.len() {
                return Err(PolicyError::Input(format!(
                    "text encoder gave {} values for {text:?}, the bundle expects {}",
                    v.len(),
                    self.task_emb.len()
                )));
            }
            v.shrink_to_fit();
            self.embeddings.insert(text.to_string(), v);
        }
        let src = self
            .embeddings
            .get(text)
            .map(Vec::as_slice)
            .unwrap_or_default();
        match which {
            Which::Task => self.task_emb.copy_from_slice(src),
            Which::Subgoal => self.subgoal_emb.copy_from_slice(src),
        }
        Ok(())
    }
}

#[derive(Clone, Copy)]
enum Which {
    Task,
    Subgoal,
}

impl Policy for OnnxPolicy {
    fn step_into(
        &mut self,
        history: &[Observation],
        task: &str,
        subgoal: &str,
        subgoal_index: usize,
        out: &mut PolicyOutput,
    ) -> Result<(), PolicyError> {
        let t0 = Instant::now();
        let m = &self.manifest;
        self.pre.fill(
            history,
            &m.points,
            &m.proprio,
            &mut self.points,
            &mut self.proprio,
        )?;
        let t1 = Instant::now();
        self.embedding(task, Which::Task)?;
        match self.manifest.variant.subgoal_input() {
            SubgoalInput::Text => self.embedding(subgoal, Which::Subgoal)?,
            SubgoalInput::Index => {
                self.subgoal_pos =
                    subgoal_index.min(self.manifest.max_subgoals.saturating_sub(1)) as i64;
            }
            SubgoalInput::None => {}
        }
        let t2 = Instant::now();
        let p_t = self.encode()?;
        let t3 = Instant::now();
        self.noise.fill(&mut self.sample);
        self.graphs.denoise(&self.ddim, &mut self.sample)?;
        let t4 = Instant::now();
        out.chunk.clear();
        out.chunk.extend_from_slice(&self.sample);
        self.manifest.action.denormalise(&mut out.chunk);
        let observed = history
            .last()
            .map(|o| o.proprio.tcp)
            .ok_or_else(|| PolicyError::Input("the observation history is empty".into()))?;
        out.first_step = compose_chunk(
            &self.manifest.action_space,
            &out.chunk,
            &observed,
            &mut out.actions,
        )?;
        out.p_t = p_t;
        out.timings = StepTimings {
            fps: t1 - t0,
            text: t2 - t1,
            encoder: t3 - t2,
            denoise: t4 - t3,
            total: t0.elapsed(),
        };
        Ok(())
    }

    fn reset(&mut self, seed: u64) {
        self.noise = GaussianNoise::new(seed);
        self.pre.reset();
    }

    fn info(&self) -> &PolicyInfo {
        &self.info
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn policy_is_send() {
        fn send<T: Send>() {}
        send::<OnnxPolicy>();
        send::<Box<dyn Policy>>();
    }
}
