//! The Rust text encoder reproduces the PyTorch / sentence-transformers reference embeddings
//! written by `sadp_train export-text-encoder` (`models/text-encoder/reference.json`).

#![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test

mod common;

use sadp_core::TextEncoder;
use sadp_policy::OnnxTextEncoder;

fn cosine(a: &[f32], b: &[f64]) -> f64 {
    let dot: f64 = a.iter().zip(b).map(|(x, y)| f64::from(*x) * y).sum();
    let na: f64 = a.iter().map(|x| f64::from(*x).powi(2)).sum::<f64>().sqrt();
    let nb: f64 = b.iter().map(|y| y * y).sum::<f64>().sqrt();
    dot / (na * nb)
}

#[test]
fn matches_pytorch_reference_and_caches() {
    let dir = common::text_encoder_dir();
    let reference: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("reference.json")).unwrap())
            .unwrap();
    let enc = OnnxTextEncoder::load(&dir, Some(&common::ort_dylib())).unwrap();
    assert_eq!(enc.id(), reference["id"].as_str().unwrap());
    assert_eq!(enc.dim(), reference["dim"].as_u64().unwrap() as usize);

    let texts: Vec<&str> = reference["texts"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| t.as_str().unwrap())
        .collect();
    let refs: Vec<Vec<f64>> = serde_json::from_value(reference["embeddings"].clone()).unwrap();
    let got = enc.encode(&texts).unwrap();
    assert_eq!(got.len(), texts.len());
    for ((text, g), r) in texts.iter().zip(&got).zip(&refs) {
        assert_eq!(g.len(), enc.dim());
        let c = cosine(g, r);
        assert!(c >= 0.9999, "{text:?}: cosine {c}");
    }
    // Different texts give clearly different embeddings (the mask is not all ones / padding).
    assert!(cosine(&got[0], &refs[5]) < 0.99);
    assert_eq!(enc.cached(), texts.len());
    let again = enc.encode(&[texts[1]]).unwrap();
    assert_eq!(again[0], got[1]);
    assert_eq!(
        enc.cached(),
        texts.len(),
        "a repeated text is served from the cache"
    );
}

#[test]
fn missing_folder_is_one_clear_line() {
    let tmp = tempfile::tempdir().unwrap();
    let err = OnnxTextEncoder::load(tmp.path(), Some(&common::ort_dylib()))
        .unwrap_err()
        .to_string();
    assert!(err.contains("encoder.json"), "{err}");
    assert!(!err.contains('\n'), "{err}");
}
