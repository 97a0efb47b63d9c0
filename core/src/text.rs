//! The text-encoder contract shared by the dataset export (`sessions`) and the policy runtime
//! (`policy`, which implements it on ONNX Runtime).

use sha2::{Digest, Sha256};

/// Why a text could not be embedded.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum TextEncoderError {
    #[error("text encoder {id}: {reason}")]
    Failed { id: String, reason: String },
}

/// A frozen sentence encoder: texts to fixed-size embeddings.
pub trait TextEncoder: Send + Sync {
    /// Identifier written into training-set manifests and policy bundles (e.g. `all-MiniLM-L6-v2`).
    fn id(&self) -> &str;
    /// Embedding dimension.
    fn dim(&self) -> usize;
    /// One embedding of length [`TextEncoder::dim`] per input text, in order.
    fn encode(&self, texts: &[&str]) -> Result<Vec<Vec<f32>>, TextEncoderError>;
}

/// A deterministic **test** encoder: hashes words into an L2-normalised vector. It is not a
/// language model and says so in its id; it exists so tests of the export run without model files.
#[derive(Debug, Clone)]
pub struct HashTestEncoder {
    dim: usize,
}

impl HashTestEncoder {
    pub const ID: &'static str = "test-hash-encoder (deterministic hashing, not a language model)";

    pub fn new(dim: usize) -> Self {
        Self { dim: dim.max(1) }
    }
}

impl TextEncoder for HashTestEncoder {
    fn id(&self) -> &str {
        Self::ID
    }

    fn dim(&self) -> usize {
        self.dim
    }

    fn encode(&self, texts: &[&str]) -> Result<Vec<Vec<f32>>, TextEncoderError> {
        Ok(texts
            .iter()
            .map(|text| {
                let mut v = vec![0f32; self.dim];
                for word in text.split_whitespace() {
                    let h = Sha256::digest(word.to_lowercase().as_bytes());
                    let idx = u64::from_le_bytes([h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7]])
                        as usize
                        % self.dim;
                    v[idx] += if h[8] & 1 == 0 { 1.0 } else { -1.0 };
                }
                let norm = v.iter().map(|x| x * x).sum::<f32>().sqrt();
                if norm > 0.0 {
                    v.iter_mut().for_each(|x| *x /= norm);
                }
                v
            })
            .collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hash_encoder_is_deterministic_and_normalised() {
        let enc = HashTestEncoder::new(16);
        let a = enc
            .encode(&["grasp the rubbish", "grasp the rubbish", "open"])
            .unwrap();
        assert_eq!(a[0], a[1]);
        assert_ne!(a[0], a[2]);
        let n: f32 = a[0].iter().map(|x| x * x).sum();
        assert!((n - 1.0).abs() < 1e-5);
        assert!(enc.id().contains("not a language model"));
    }
}
