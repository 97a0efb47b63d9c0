//! Loading a policy bundle folder: `policy.json` validated against the robot and the text
//! encoder, the graphs loaded and their inputs / outputs checked against the variant and the
//! format (format 3: `film_step.onnx` and a denoiser on FiLM inputs), and the bundle hash for
//! the episode metadata.

use std::io::Read;
use std::path::Path;

use ort::session::Session;
use sha2::{Digest, Sha256};

use crate::runtime::{SessionOptions, environment, load_session};
use crate::{EncoderSpec, Manifest, PolicyError, RobotSpec, SubgoalInput};

/// The loaded, validated parts of a bundle.
pub(crate) struct LoadedBundle {
    pub(crate) manifest: Manifest,
    pub(crate) encoder: Session,
    /// Format 3: timestep → the timestep's part of every FiLM.
    pub(crate) film_step: Option<Session>,
    pub(crate) denoiser: Session,
    pub(crate) hash: String,
}

/// The graph file of format 3 that maps timesteps to their FiLM part.
pub(crate) const FILM_STEP_GRAPH: &str = "film_step.onnx";

/// SHA-256 (hex) over the bundle's files, each as `name\0bytes` (`film_step.onnx` only where
/// there is one, so the hash of a format 1–2 bundle is what it always was).
pub fn bundle_hash(dir: &Path) -> Result<String, PolicyError> {
    let mut h = Sha256::new();
    let mut buf = vec![0u8; 1 << 16];
    for name in [
        "policy.json",
        "encoder.onnx",
        FILM_STEP_GRAPH,
        "denoiser.onnx",
    ] {
        let path = dir.join(name);
        if name == FILM_STEP_GRAPH && !path.is_file() {
            continue;
        }
        let mut f = std::fs::File::open(&path).map_err(|e| PolicyError::File {
            path: path.clone(),
            reason: e.to_string(),
        })?;
        h.update(name.as_bytes());
        h.update([0u8]);
        loop {
            let n = f.read(&mut buf).map_err(|e| PolicyError::File {
                path: path.clone(),
                reason: e.to_string(),
            })?;
            if n == 0 {
                break;
            }
            h.update(&buf[..n]);
        }
    }
    Ok(hex::encode(h.finalize()))
}

fn require_io(
    session: &Session,
    path: &Path,
    inputs: &[&str],
    outputs: &[&str],
) -> Result<(), PolicyError> {
    for name in inputs {
        if !session.inputs().iter().any(|i| i.name() == *name) {
            let have: Vec<&str> = session.inputs().iter().map(|i| i.name()).collect();
            return Err(PolicyError::Graph {
                path: path.to_path_buf(),
                reason: format!("input {name:?} missing (graph has {have:?})"),
            });
        }
    }
    for name in outputs {
        if !session.outputs().iter().any(|o| o.name() == *name) {
            let have: Vec<&str> = session.outputs().iter().map(|o| o.name()).collect();
            return Err(PolicyError::Graph {
                path: path.to_path_buf(),
                reason: format!("output {name:?} missing (graph has {have:?})"),
            });
        }
    }
    Ok(())
}

/// The encoder graph's input names for a manifest, in the order the trainer exports them.
pub(crate) fn encoder_inputs(m: &Manifest) -> Vec<&'static str> {
    let mut v = vec!["points", "proprio", "task_emb"];
    match m.variant.subgoal_input() {
        SubgoalInput::Text => v.push("subgoal_emb"),
        SubgoalInput::Index => v.push("subgoal_pos"),
        SubgoalInput::None => {}
    }
    v
}

/// The encoder graph's outputs: `cond`, format 3's `film_cond`, and p_t for a head.
pub(crate) fn encoder_outputs(m: &Manifest) -> Vec<&'static str> {
    let mut v = vec!["cond"];
    if m.hoisted_film() {
        v.push("film_cond");
    }
    if m.variant.has_head() {
        v.push("continuation");
    }
    v
}

/// The denoiser graph's inputs: `(sample, film)` in format 3, `(sample, timestep, cond)` before.
pub(crate) fn denoiser_inputs(m: &Manifest) -> &'static [&'static str] {
    if m.hoisted_film() {
        &["sample", "film"]
    } else {
        &["sample", "timestep", "cond"]
    }
}

pub(crate) fn load_bundle(
    dir: &Path,
    robot: &RobotSpec,
    text: Option<&EncoderSpec>,
    ort_dylib: Option<&Path>,
    options: &SessionOptions,
) -> Result<LoadedBundle, PolicyError> {
    if !dir.is_dir() {
        return Err(PolicyError::File {
            path: dir.to_path_buf(),
            reason: "not a policy bundle folder (missing)".into(),
        });
    }
    let json = dir.join("policy.json");
    let manifest = Manifest::read(&json)?;
    manifest.check_against(&json, robot, text)?;
    let inputs = encoder_inputs(&manifest);
    if let Some(named) = &manifest.encoder_inputs
        && named.iter().map(String::as_str).ne(inputs.iter().copied())
    {
        return Err(PolicyError::field(
            &json,
            "graphs.encoder.inputs",
            format!(
                "{named:?} do not fit variant {} (expected {inputs:?})",
                manifest.variant
            ),
        ));
    }
    let env = environment(ort_dylib)?;
    let enc_path = dir.join("encoder.onnx");
    let den_path = dir.join("denoiser.onnx");
    let encoder = load_session(env, &enc_path, options)?;
    require_io(&encoder, &enc_path, &inputs, &encoder_outputs(&manifest))?;
    let film_step = if manifest.hoisted_film() {
        let path = dir.join(FILM_STEP_GRAPH);
        let s = load_session(env, &path, options)?;
        require_io(&s, &path, &["timestep"], &["film_step"])?;
        Some(s)
    } else {
        None
    };
    let denoiser = load_session(env, &den_path, options)?;
    require_io(&denoiser, &den_path, denoiser_inputs(&manifest), &["eps"])?;
    let hash = bundle_hash(dir)?;
    Ok(LoadedBundle {
        manifest,
        encoder,
        film_step,
        denoiser,
        hash,
    })
}
