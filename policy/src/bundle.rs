//! Loading a policy bundle folder: `policy.json` validated against the robot and the text
//! encoder, both graphs loaded and their inputs / outputs checked against the variant, and the
//! bundle hash for the episode metadata.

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
    pub(crate) denoiser: Session,
    pub(crate) hash: String,
}

/// SHA-256 (hex) over the bundle's files, each as `name\0bytes`.
pub fn bundle_hash(dir: &Path) -> Result<String, PolicyError> {
    let mut h = Sha256::new();
    let mut buf = vec![0u8; 1 << 16];
    for name in ["policy.json", "encoder.onnx", "denoiser.onnx"] {
        let path = dir.join(name);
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
    let mut outputs = vec!["cond"];
    if manifest.variant.has_head() {
        outputs.push("continuation");
    }
    require_io(&encoder, &enc_path, &inputs, &outputs)?;
    let denoiser = load_session(env, &den_path, options)?;
    require_io(
        &denoiser,
        &den_path,
        &["sample", "timestep", "cond"],
        &["eps"],
    )?;
    let hash = bundle_hash(dir)?;
    Ok(LoadedBundle {
        manifest,
        encoder,
        denoiser,
        hash,
    })
}
