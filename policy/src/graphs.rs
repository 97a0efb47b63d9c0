//! The bundle's graphs bound for batch 1, and the two ways the denoiser is conditioned:
//!
//! - format 3 (FiLM hoisted): `film_step.onnx` runs once at load for the schedule's timesteps
//!   (the table [T, F]); per step `encoder.onnx` gives `film_cond` [F]; each of the T denoiser
//!   calls takes `film = table[i] + film_cond`.
//! - formats 1–2: each denoiser call takes `(sample, timestep, cond)`.
//!
//! Every tensor is bound once at load ([`BoundGraph`]): a step copies into and out of them and
//! allocates nothing.

use std::path::Path;

use ort::session::Session;
use ort::value::TensorRef;

use crate::binding::{BoundGraph, declared_len};
use crate::bundle::{FILM_STEP_GRAPH, LoadedBundle, encoder_outputs};
use crate::error::one_line;
use crate::{Ddim, Manifest, PolicyError, SubgoalInput};

const ENCODER: &str = "encoder.onnx";
const DENOISER: &str = "denoiser.onnx";

/// Raw step inputs already normalised: what the encoder takes.
pub(crate) struct EncoderFeeds<'a> {
    pub(crate) points: &'a [f32],
    pub(crate) proprio: &'a [f32],
    pub(crate) task_emb: &'a [f32],
    pub(crate) subgoal_emb: &'a [f32],
    pub(crate) subgoal_pos: i64,
}

/// The encoder and denoiser of a loaded bundle, bound; the FiLM table of format 3.
pub(crate) struct Graphs {
    encoder: BoundGraph,
    denoiser: BoundGraph,
    /// Format 3: the timestep part of every FiLM for each scheduler timestep, [T, F].
    film_table: Option<Vec<f32>>,
    subgoal: SubgoalInput,
    has_head: bool,
}

fn graph_err(path: &Path, reason: impl Into<String>) -> PolicyError {
    PolicyError::Graph {
        path: path.to_path_buf(),
        reason: reason.into(),
    }
}

/// Values per batch row that `session` declares for its input or output `name`.
fn width(session: &Session, path: &Path, name: &str, input: bool) -> Result<usize, PolicyError> {
    let outlets = if input {
        session.inputs()
    } else {
        session.outputs()
    };
    let outlet = outlets
        .iter()
        .find(|o| o.name() == name)
        .ok_or_else(|| graph_err(path, format!("{name:?} missing")))?;
    declared_len(outlet.dtype(), name).map_err(|e| graph_err(path, e))
}

/// Runs `film_step.onnx` once for `timesteps`: the table [T, F] of the FiLM's timestep part.
fn film_table(
    mut session: Session,
    path: &Path,
    timesteps: &[i64],
    film: usize,
) -> Result<Vec<f32>, PolicyError> {
    let err = |e: &dyn std::fmt::Display| PolicyError::Inference {
        graph: FILM_STEP_GRAPH.to_string(),
        reason: one_line(&e.to_string()),
    };
    let ts = TensorRef::from_array_view(([timesteps.len()], timesteps)).map_err(|e| err(&e))?;
    let out = session
        .run(ort::inputs!["timestep" => ts])
        .map_err(|e| err(&e))?;
    let (_, table) = out["film_step"]
        .try_extract_tensor::<f32>()
        .map_err(|e| err(&e))?;
    if table.len() != timesteps.len() * film {
        return Err(graph_err(
            path,
            format!(
                "film_step gives {} values for {} timesteps, the denoiser takes {film} per call",
                table.len(),
                timesteps.len()
            ),
        ));
    }
    if table.iter().any(|v| !v.is_finite()) {
        return Err(PolicyError::Output(format!(
            "{FILM_STEP_GRAPH} produced a non-finite FiLM"
        )));
    }
    Ok(table.to_vec())
}

impl Graphs {
    /// Binds the graphs of `b` for batch 1 and, in format 3, computes the FiLM table for the
    /// schedule's `timesteps`.
    pub(crate) fn bind(
        dir: &Path,
        b: LoadedBundle,
        timesteps: &[i64],
    ) -> Result<(Self, Manifest), PolicyError> {
        let m = b.manifest;
        let (n, p, e) = (m.n_obs, m.n_points, m.text_encoder.dim);
        let enc_path = dir.join(ENCODER);
        let den_path = dir.join(DENOISER);
        let mut f32_in = vec![
            ("points", vec![1, n, p, 3]),
            ("proprio", vec![1, n, m.proprio_dim]),
            ("task_emb", vec![1, e]),
        ];
        let mut i64_in = Vec::new();
        match m.variant.subgoal_input() {
            SubgoalInput::Text => f32_in.push(("subgoal_emb", vec![1, e])),
            SubgoalInput::Index => i64_in.push(("subgoal_pos", vec![1])),
            SubgoalInput::None => {}
        }
        let enc_out = encoder_outputs(&m);
        let encoder = BoundGraph::new(b.encoder, &enc_path, ENCODER, &f32_in, &i64_in, &enc_out)?;
        if m.variant.has_head() && encoder.output_len("continuation") != 1 {
            return Err(graph_err(
                &enc_path,
                format!(
                    "continuation has {} values per batch row, expected 1",
                    encoder.output_len("continuation")
                ),
            ));
        }
        let chunk = m.horizon * m.action_dim;
        let sample = ("sample", vec![1, m.horizon, m.action_dim]);
        let eps = ["eps"];
        let (denoiser, film_table) = if m.hoisted_film() {
            let film = width(&b.denoiser, &den_path, "film", true)?;
            if encoder.output_len("film_cond") != film {
                return Err(graph_err(
                    &enc_path,
                    format!(
                        "film_cond has {} values, the denoiser's film input takes {film}",
                        encoder.output_len("film_cond")
                    ),
                ));
            }
            let session = b.film_step.ok_or_else(|| PolicyError::File {
                path: dir.join(FILM_STEP_GRAPH),
                reason: "missing (format 3 bundles have one)".into(),
            })?;
            let table = film_table(session, &dir.join(FILM_STEP_GRAPH), timesteps, film)?;
            let inputs = [sample, ("film", vec![1, film])];
            let den = BoundGraph::new(b.denoiser, &den_path, DENOISER, &inputs, &[], &eps)?;
            (den, Some(table))
        } else {
            let cond = encoder.output_len("cond");
            let inputs = [sample, ("cond", vec![1, cond])];
            let ts = [("timestep", vec![1])];
            let den = BoundGraph::new(b.denoiser, &den_path, DENOISER, &inputs, &ts, &eps)?;
            (den, None)
        };
        if denoiser.output_len("eps") != chunk {
            return Err(graph_err(
                &den_path,
                format!(
                    "eps has {} values per batch row, the bundle's chunk has {chunk} (horizon x dims.action)",
                    denoiser.output_len("eps")
                ),
            ));
        }
        let graphs = Self {
            encoder,
            denoiser,
            film_table,
            subgoal: m.variant.subgoal_input(),
            has_head: m.variant.has_head(),
        };
        Ok((graphs, m))
    }

    /// Runs the encoder on normalised inputs; returns p_t (clamped to [0, 1]) for a head.
    pub(crate) fn encode(&mut self, f: &EncoderFeeds<'_>) -> Result<Option<f32>, PolicyError> {
        let enc = &mut self.encoder;
        enc.set_f32("points", f.points)?;
        enc.set_f32("proprio", f.proprio)?;
        enc.set_f32("task_emb", f.task_emb)?;
        match self.subgoal {
            SubgoalInput::Text => enc.set_f32("subgoal_emb", f.subgoal_emb)?,
            SubgoalInput::Index => enc.set_i64("subgoal_pos", f.subgoal_pos)?,
            SubgoalInput::None => {}
        }
        enc.run()?;
        let film = self.film_table.is_some();
        for name in ["cond", "film_cond"] {
            if (name == "cond" || film) && self.encoder.output(name)?.iter().any(|v| !v.is_finite())
            {
                return Err(PolicyError::Output(format!(
                    "encoder.onnx produced a non-finite {name}"
                )));
            }
        }
        if !self.has_head {
            return Ok(None);
        }
        match self.encoder.output("continuation")?.first() {
            Some(v) if v.is_finite() => Ok(Some(v.clamp(0.0, 1.0))),
            other => Err(PolicyError::Output(format!(
                "encoder.onnx continuation is {other:?}"
            ))),
        }
    }

    /// DDIM from `sample` (the initial noise, normalised) over the denoiser, conditioned on the
    /// last [`Graphs::encode`]; leaves the denoised chunk in `sample`.
    pub(crate) fn denoise(&mut self, ddim: &Ddim, sample: &mut [f32]) -> Result<(), PolicyError> {
        if self.film_table.is_none() {
            let cond = self.encoder.output("cond")?;
            self.denoiser.set_f32("cond", cond)?;
        }
        for (i, &t) in ddim.timesteps().iter().enumerate() {
            self.denoiser.set_f32("sample", sample)?;
            match &self.film_table {
                Some(table) => {
                    let film_cond = self.encoder.output("film_cond")?;
                    let film = self.denoiser.f32_mut("film")?;
                    let row = table.chunks_exact(film.len()).nth(i).ok_or_else(|| {
                        PolicyError::Input(format!(
                            "timestep {t} (step {i}) is not in the FiLM table"
                        ))
                    })?;
                    for ((f, s), c) in film.iter_mut().zip(row).zip(film_cond) {
                        *f = s + c;
                    }
                }
                None => self.denoiser.set_i64("timestep", t)?,
            }
            self.denoiser.run()?;
            let eps = self.denoiser.output("eps")?;
            if eps.len() != sample.len() {
                return Err(PolicyError::Input(format!(
                    "sample: {} values, the denoiser's chunk has {}",
                    sample.len(),
                    eps.len()
                )));
            }
            ddim.step(eps, t, sample);
        }
        if sample.iter().any(|v| !v.is_finite()) {
            return Err(PolicyError::Output(
                "the denoised action chunk is not finite".into(),
            ));
        }
        Ok(())
    }

    /// The last encoder's condition c (for tools and tests).
    pub(crate) fn cond(&self) -> &[f32] {
        self.encoder.output("cond").unwrap_or_default()
    }
}
