//! `Policy::step` end to end on a trainer-built bundle: history → FPS → encoder → DDIM → actions,
//! seeded, variant-aware, with errors for bad inputs.

#![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test

mod common;

use std::sync::Arc;

use sadp_core::{Observation, Pose, Proprio, TextEncoder, TextEncoderError};
use sadp_policy::{LoadOptions, OnnxPolicy, Policy, PolicyOutput, RobotSpec};

/// The tiny bundles are trained on the synthetic set, whose texts are fixed random vectors with
/// the id "synthetic-random": this stand-in has that id and dim (the real encoder has its own
/// test in text_encoder.rs). It counts calls to check the policy's embedding cache.
struct SyntheticEncoder(std::sync::atomic::AtomicUsize);

impl TextEncoder for SyntheticEncoder {
    fn id(&self) -> &str {
        "synthetic-random"
    }
    fn dim(&self) -> usize {
        384
    }
    fn encode(&self, texts: &[&str]) -> Result<Vec<Vec<f32>>, TextEncoderError> {
        self.0
            .fetch_add(texts.len(), std::sync::atomic::Ordering::SeqCst);
        Ok(texts
            .iter()
            .map(|t| {
                (0..384)
                    .map(|i| ((i * 31 + t.len() * 7) % 17) as f32 / 17.0 - 0.5)
                    .collect()
            })
            .collect())
    }
}

fn obs(t: f64, n: usize) -> Observation {
    Observation {
        t,
        proprio: Proprio {
            joint_positions: [0.1; 6],
            joint_velocities: [0.0; 6],
            tcp: Pose::IDENTITY,
            gripper: 1.0,
        },
        target_points: (0..n)
            .map(|i| {
                let a = i as f32 * 0.37 + t as f32;
                [0.1 * a.cos(), 0.4 + 0.1 * a.sin(), 0.02 * (i % 5) as f32]
            })
            .collect(),
        rgb: None,
        depth: None,
    }
}

#[test]
fn step_is_seeded_finite_and_cached() {
    let enc = Arc::new(SyntheticEncoder(0.into()));
    let options = LoadOptions::default().with_ort_dylib(common::ort_dylib());
    let mut p = OnnxPolicy::load(
        common::tiny_bundle(),
        &RobotSpec::new("sim"),
        Some(enc.clone()),
        &options,
    )
    .unwrap();
    let history = [obs(0.0, 700), obs(0.1, 700)];
    p.reset(5);
    let a = p
        .step(&history, "put the block on the plate", "grasp the block", 1)
        .unwrap();
    assert_eq!(a.actions.len(), 4);
    assert_eq!(a.chunk.len(), 4 * p.info().action_dim);
    assert!(a.chunk.iter().all(|v| v.is_finite()));
    assert!(a.actions.iter().all(|x| (0.0..=1.0).contains(&x.gripper)));
    // The commanded step (row 0 against the newest observation's TCP) is within the limit.
    let space = p.info().action_space;
    let tcp = history[1].proprio.tcp;
    let step = (0..3)
        .map(|i| (a.actions[0].tcp.position[i] - tcp.position[i]).powi(2))
        .sum::<f64>()
        .sqrt();
    assert!(step <= space.step_limit_m() * (1.0 + 1e-9), "{step} m");
    assert!(
        (a.first_step.commanded_m - step).abs() < 1e-9,
        "{:?}",
        a.first_step
    );
    let p_t = a.p_t.unwrap();
    assert!(p_t > 0.0 && p_t < 1.0, "{p_t}");
    assert!(a.timings.total >= a.timings.denoise);
    p.reset(5);
    let b = p
        .step(&history, "put the block on the plate", "grasp the block", 1)
        .unwrap();
    assert_eq!(a.chunk, b.chunk, "same seed, same chunk");
    assert_eq!(
        enc.0.load(std::sync::atomic::Ordering::SeqCst),
        2,
        "texts embedded once"
    );
    p.reset(6);
    let c = p
        .step(&history, "put the block on the plate", "grasp the block", 1)
        .unwrap();
    assert_ne!(a.chunk, c.chunk, "another seed, another sample");
    // A single observation is edge-padded; a small cloud is repeated; step_into reuses buffers.
    let mut out = PolicyOutput::default();
    p.step_into(
        &[obs(0.2, 10)],
        "put the block on the plate",
        "lift the block",
        2,
        &mut out,
    )
    .unwrap();
    assert_eq!(out.actions.len(), 4);
    // Bad inputs are errors, not panics.
    let err = p.step(&[], "t", "s", 0).unwrap_err().to_string();
    assert!(err.contains("history is empty"), "{err}");
    let err = p.step(&[obs(0.3, 0)], "t", "s", 0).unwrap_err().to_string();
    assert!(err.contains("empty"), "{err}");
}

#[test]
fn headless_variant_has_no_p_t_and_needs_an_encoder_for_texts() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("task_only");
    common::make_bundle(&dir, "task_only", true);
    let options = LoadOptions::default().with_ort_dylib(common::ort_dylib());
    let mut no_text = OnnxPolicy::load(&dir, &RobotSpec::new("sim"), None, &options).unwrap();
    let err = no_text
        .step(&[obs(0.0, 600)], "t", "s", 0)
        .unwrap_err()
        .to_string();
    assert!(err.contains("no text encoder"), "{err}");
    let enc = Arc::new(SyntheticEncoder(0.into()));
    let mut p = OnnxPolicy::load(&dir, &RobotSpec::new("ur5e"), Some(enc), &options).unwrap();
    let out = p
        .step(&[obs(0.0, 600)], "open the drawer", "ignored", 0)
        .unwrap();
    assert_eq!(out.p_t, None);
    assert_eq!(out.actions.len(), 4);
}
