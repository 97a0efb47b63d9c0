//! `OnnxTextEncoder` (DESIGN.md §4.7): the exported sentence encoder on ONNX Runtime with the
//! Rust `tokenizers` crate, pooling and normalisation as `encoder.json` says, and an embedding
//! cache keyed by text (subgoal texts repeat every step).
//!
//! The shipped `tokenizer.json` pads every input to 128 tokens: the encoder feeds the tokenizer's
//! own attention mask and cuts the padding off before the graph runs (the masked pooling makes
//! the result identical, and 128 → ~10 tokens is much faster).

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use ort::session::Session;
use ort::value::TensorRef;
use sadp_core::{TextEncoder, TextEncoderError};
use serde::Deserialize;
use tokenizers::Tokenizer;

use crate::error::one_line;
use crate::runtime::{SessionOptions, environment, load_session};
use crate::{EncoderSpec, PolicyError};

/// How token states become one vector (only used when the graph outputs token states).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
enum Pooling {
    Mean,
    Cls,
    Eos,
    None,
}

#[derive(Debug, Clone, Deserialize)]
struct EncoderJson {
    id: String,
    dim: usize,
    #[serde(default = "default_pooling")]
    pooling: Pooling,
    #[serde(default = "yes")]
    normalise: bool,
    #[serde(default = "default_max_length")]
    max_length: usize,
    #[serde(default = "default_inputs")]
    inputs: Vec<String>,
    #[serde(default = "default_outputs")]
    outputs: Vec<String>,
    #[serde(default = "default_tokenizer")]
    tokenizer: String,
}

fn default_pooling() -> Pooling {
    Pooling::Mean
}
fn yes() -> bool {
    true
}
fn default_max_length() -> usize {
    128
}
fn default_inputs() -> Vec<String> {
    vec!["input_ids".into(), "attention_mask".into()]
}
fn default_outputs() -> Vec<String> {
    vec!["embedding".into()]
}
fn default_tokenizer() -> String {
    "tokenizer.json".into()
}

/// The frozen text encoder on ONNX Runtime. `Send + Sync`; encoding is serialised internally.
pub struct OnnxTextEncoder {
    dir: PathBuf,
    cfg: EncoderJson,
    tokenizer: Tokenizer,
    session: Mutex<Session>,
    cache: Mutex<HashMap<String, Vec<f32>>>,
}

impl std::fmt::Debug for OnnxTextEncoder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("OnnxTextEncoder")
            .field("dir", &self.dir)
            .field("id", &self.cfg.id)
            .field("dim", &self.cfg.dim)
            .finish()
    }
}

impl OnnxTextEncoder {
    /// Loads `dir` (`model.onnx`, `tokenizer.json`, `encoder.json`); `ort_dylib` overrides
    /// `ORT_DYLIB_PATH`. Each failure is one line naming the file or field.
    pub fn load(dir: &Path, ort_dylib: Option<&Path>) -> Result<Self, PolicyError> {
        Self::load_with(dir, ort_dylib, &SessionOptions::default())
    }

    /// [`OnnxTextEncoder::load`] with explicit session options.
    pub fn load_with(
        dir: &Path,
        ort_dylib: Option<&Path>,
        options: &SessionOptions,
    ) -> Result<Self, PolicyError> {
        let json_path = dir.join("encoder.json");
        let text = std::fs::read_to_string(&json_path).map_err(|e| PolicyError::File {
            path: json_path.clone(),
            reason: format!(
                "{e} (export one with `python -m sadp_train export-text-encoder --out {}`)",
                dir.display()
            ),
        })?;
        let cfg: EncoderJson = serde_json::from_str(&text)
            .map_err(|e| PolicyError::field(&json_path, "(json)", e.to_string()))?;
        if cfg.dim == 0 {
            return Err(PolicyError::field(&json_path, "dim", "must be at least 1"));
        }
        if cfg.inputs.is_empty() || cfg.outputs.is_empty() {
            return Err(PolicyError::field(
                &json_path,
                "inputs/outputs",
                "must name the graph's inputs and output",
            ));
        }
        let tok_path = dir.join(&cfg.tokenizer);
        if !tok_path.is_file() {
            return Err(PolicyError::File {
                path: tok_path,
                reason: "missing".into(),
            });
        }
        let tokenizer = Tokenizer::from_file(&tok_path).map_err(|e| PolicyError::File {
            path: tok_path.clone(),
            reason: format!("not a tokenizer.json: {}", one_line(&e.to_string())),
        })?;
        let env = environment(ort_dylib)?;
        let model = dir.join("model.onnx");
        let session = load_session(env, &model, options)?;
        for name in &cfg.inputs {
            if !session.inputs().iter().any(|i| i.name() == name) {
                return Err(PolicyError::Graph {
                    path: model,
                    reason: format!("no input {name:?} (encoder.json inputs)"),
                });
            }
        }
        if !session.outputs().iter().any(|o| o.name() == cfg.outputs[0]) {
            return Err(PolicyError::Graph {
                path: model,
                reason: format!("no output {:?} (encoder.json outputs)", cfg.outputs[0]),
            });
        }
        Ok(Self {
            dir: dir.to_path_buf(),
            cfg,
            tokenizer,
            session: Mutex::new(session),
            cache: Mutex::new(HashMap::new()),
        })
    }

    /// The id and dimension (what a bundle's `text_encoder` must match).
    pub fn spec(&self) -> EncoderSpec {
        EncoderSpec::new(&self.cfg.id, self.cfg.dim)
    }

    /// The folder the encoder was loaded from.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Number of distinct texts in the embedding cache.
    pub fn cached(&self) -> usize {
        self.cache.lock().map(|c| c.len()).unwrap_or(0)
    }

    /// Embeds one text, from the cache when it was seen before.
    pub fn embed(&self, text: &str) -> Result<Vec<f32>, PolicyError> {
        if let Ok(cache) = self.cache.lock()
            && let Some(v) = cache.get(text)
        {
            return Ok(v.clone());
        }
        let v = self.embed_uncached(text)?;
        if let Ok(mut cache) = self.cache.lock() {
            cache.insert(text.to_string(), v.clone());
        }
        Ok(v)
    }

    fn embed_uncached(&self, text: &str) -> Result<Vec<f32>, PolicyError> {
        let fail = |reason: String| PolicyError::Inference {
            graph: format!("text encoder {}", self.cfg.id),
            reason,
        };
        let enc = self
            .tokenizer
            .encode(text, true)
            .map_err(|e| fail(format!("tokenizing {text:?}: {}", one_line(&e.to_string()))))?;
        let mask_all = enc.get_attention_mask();
        // Keep the real tokens: cut the padding (mask 0) at the end, and never exceed max_length.
        let len = mask_all
            .iter()
            .rposition(|&m| m != 0)
            .map_or(0, |i| i + 1)
            .min(self.cfg.max_length.max(1));
        if len == 0 {
            return Err(fail(format!("{text:?} has no tokens")));
        }
        let ids: Vec<i64> = enc.get_ids()[..len].iter().map(|&x| i64::from(x)).collect();
        let mask: Vec<i64> = mask_all[..len].iter().map(|&x| i64::from(x)).collect();
        let types: Vec<i64> = enc.get_type_ids()[..len]
            .iter()
            .map(|&x| i64::from(x))
            .collect();
        let shape = [1usize, len];
        let mut session = self
            .session
            .lock()
            .map_err(|_| fail("session lock poisoned".into()))?;
        let mut inputs = Vec::with_capacity(self.cfg.inputs.len());
        for name in &self.cfg.inputs {
            let data = match name.as_str() {
                "input_ids" => &ids,
                "attention_mask" => &mask,
                "token_type_ids" => &types,
                other => return Err(fail(format!("unknown input {other:?} in encoder.json"))),
            };
            let t = TensorRef::from_array_view((shape, data.as_slice()))
                .map_err(|e| fail(one_line(&e.to_string())))?;
            inputs.push((name.as_str(), t));
        }
        let out = session
            .run(inputs)
            .map_err(|e| fail(one_line(&e.to_string())))?;
        let (oshape, data) = out[self.cfg.outputs[0].as_str()]
            .try_extract_tensor::<f32>()
            .map_err(|e| fail(one_line(&e.to_string())))?;
        let d = self.cfg.dim;
        let mut v = match oshape.len() {
            2 if data.len() == d => data.to_vec(),
            3 if data.len() == len * d => pool(data, &mask, d, self.cfg.pooling),
            _ => {
                return Err(fail(format!(
                    "output shape {oshape:?}, expected [1, {d}] or [1, {len}, {d}]"
                )));
            }
        };
        if self.cfg.normalise {
            let n = v.iter().map(|x| x * x).sum::<f32>().sqrt().max(1e-12);
            v.iter_mut().for_each(|x| *x /= n);
        }
        if v.iter().any(|x| !x.is_finite()) {
            return Err(fail(format!("non-finite embedding for {text:?}")));
        }
        Ok(v)
    }
}

/// Pools token states [len, d] with the tokenizer's attention mask.
fn pool(states: &[f32], mask: &[i64], d: usize, pooling: Pooling) -> Vec<f32> {
    let rows = states.chunks(d);
    match pooling {
        Pooling::Cls => states[..d].to_vec(),
        Pooling::Eos => {
            let last = mask.iter().rposition(|&m| m != 0).unwrap_or(0);
            states[last * d..(last + 1) * d].to_vec()
        }
        Pooling::Mean | Pooling::None => {
            let mut acc = vec![0f32; d];
            let mut count = 0f32;
            for (row, &m) in rows.zip(mask) {
                if m != 0 {
                    acc.iter_mut().zip(row).for_each(|(a, x)| *a += x);
                    count += 1.0;
                }
            }
            acc.iter_mut().for_each(|a| *a /= count.max(1e-9));
            acc
        }
    }
}

impl TextEncoder for OnnxTextEncoder {
    fn id(&self) -> &str {
        &self.cfg.id
    }

    fn dim(&self) -> usize {
        self.cfg.dim
    }

    fn encode(&self, texts: &[&str]) -> Result<Vec<Vec<f32>>, TextEncoderError> {
        texts
            .iter()
            .map(|t| {
                self.embed(t).map_err(|e| TextEncoderError::Failed {
                    id: self.cfg.id.clone(),
                    reason: e.to_string(),
                })
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mean_pooling_ignores_padding() {
        let states = [1.0, 2.0, 3.0, 4.0, 100.0, 100.0];
        let v = pool(&states, &[1, 1, 0], 2, Pooling::Mean);
        assert_eq!(v, vec![2.0, 3.0]);
        assert_eq!(pool(&states, &[1, 1, 0], 2, Pooling::Eos), vec![3.0, 4.0]);
        assert_eq!(pool(&states, &[1, 1, 0], 2, Pooling::Cls), vec![1.0, 2.0]);
    }
}
