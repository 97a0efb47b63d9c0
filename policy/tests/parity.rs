//! Parity with the trainer: bundles built by `sadp-train` (synthetic set, a few fit steps,
//! `sadp-train export`) carry PyTorch reference outputs in `parity.safetensors`; the Rust runtime
//! reproduces the action chunk (‖Δ‖/‖ref‖ ≤ 1e-4, same noise) and p_t (|Δ| ≤ 1e-5), for every
//! variant.

#![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test

mod common;

use std::path::Path;

use sadp_policy::{LoadOptions, OnnxPolicy, RawInputs, RobotSpec};
use safetensors::SafeTensors;

fn tensor_f32(st: &SafeTensors<'_>, name: &str) -> (Vec<usize>, Vec<f32>) {
    let t = st.tensor(name).unwrap_or_else(|e| panic!("{name}: {e}"));
    assert_eq!(t.dtype(), safetensors::Dtype::F32, "{name}");
    let v = t
        .data()
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect();
    (t.shape().to_vec(), v)
}

fn tensor_i64(st: &SafeTensors<'_>, name: &str) -> Vec<i64> {
    let t = st.tensor(name).unwrap();
    assert_eq!(t.dtype(), safetensors::Dtype::I64, "{name}");
    t.data()
        .chunks_exact(8)
        .map(|b| i64::from_le_bytes(b.try_into().unwrap()))
        .collect()
}

fn check_bundle(dir: &Path, variant: &str) {
    let options = LoadOptions::default().with_ort_dylib(common::ort_dylib());
    let mut policy = OnnxPolicy::load(dir, &RobotSpec::new("sim"), None, &options).unwrap();
    assert_eq!(policy.manifest().variant.name(), variant);
    let bytes = std::fs::read(dir.join("parity.safetensors")).unwrap();
    let st = SafeTensors::deserialize(&bytes).unwrap();
    let spec: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("parity.json")).unwrap()).unwrap();
    let cases = spec["cases"].as_u64().unwrap() as usize;
    assert!(cases >= 2);
    let (_, points) = tensor_f32(&st, "points");
    let (_, proprio) = tensor_f32(&st, "proprio");
    let (eshape, task) = tensor_f32(&st, "task_emb");
    let (_, subgoal) = tensor_f32(&st, "subgoal_emb");
    let pos = tensor_i64(&st, "subgoal_pos");
    let (nshape, noise) = tensor_f32(&st, "noise");
    let (_, action) = tensor_f32(&st, "action");
    let has_head = policy.manifest().variant.has_head();
    let cont = has_head.then(|| tensor_f32(&st, "continuation").1);
    assert_eq!(
        st.names().contains(&"continuation"),
        has_head,
        "fixtures carry p_t iff the variant has a head"
    );
    let (pn, qn, e, hn) = (
        points.len() / cases,
        proprio.len() / cases,
        eshape[1],
        nshape[1] * nshape[2],
    );
    let atol = spec["tolerance"]["action"]["atol"].as_f64().unwrap_or(2e-4) as f32;
    let rtol = spec["tolerance"]["action"]["rtol"].as_f64().unwrap_or(1e-4) as f32;
    let mut chunk = vec![0f32; hn];
    let mut worst_rel = 0f64;
    for k in 0..cases {
        let inputs = RawInputs {
            points: &points[k * pn..(k + 1) * pn],
            proprio: &proprio[k * qn..(k + 1) * qn],
            task_emb: &task[k * e..(k + 1) * e],
            subgoal_emb: &subgoal[k * e..(k + 1) * e],
            subgoal_pos: pos[k],
        };
        let p_t = policy
            .infer(&inputs, Some(&noise[k * hn..(k + 1) * hn]), &mut chunk)
            .unwrap();
        let want = &action[k * hn..(k + 1) * hn];
        let diff: f64 = chunk
            .iter()
            .zip(want)
            .map(|(a, b)| f64::from(a - b).powi(2))
            .sum::<f64>()
            .sqrt();
        let norm: f64 = want
            .iter()
            .map(|b| f64::from(*b).powi(2))
            .sum::<f64>()
            .sqrt();
        let rel = diff / norm;
        worst_rel = worst_rel.max(rel);
        assert!(rel <= 1e-4, "{variant} case {k}: ‖Δ‖/‖ref‖ = {rel:e}");
        for (i, (a, b)) in chunk.iter().zip(want).enumerate() {
            assert!(
                (a - b).abs() <= atol + rtol * b.abs(),
                "{variant} case {k} value {i}: {a} vs {b}"
            );
        }
        match (&cont, p_t) {
            (Some(c), Some(p)) => assert!(
                (p - c[k]).abs() <= 1e-5,
                "{variant} case {k}: p_t {p} vs {}",
                c[k]
            ),
            (None, None) => {}
            (c, p) => panic!(
                "{variant}: reference p_t {:?}, runtime {p:?}",
                c.as_ref().map(|c| c[k])
            ),
        }
    }
    // The cases differ, so reproducing them is not trivial.
    assert!(
        action[..hn]
            .iter()
            .zip(&action[(cases - 1) * hn..])
            .any(|(a, b)| (a - b).abs() > 1e-4)
    );
    eprintln!("{variant}: {cases} cases, worst ‖Δ‖/‖ref‖ = {worst_rel:e}");
}

#[test]
fn reproduces_trainer_fixtures_for_every_variant() {
    let tmp = tempfile::tempdir().unwrap();
    for variant in [
        "sadp",
        "task_only",
        "no_sg_action",
        "sg_index",
        "sg_action_only",
    ] {
        let dir = tmp.path().join(variant);
        common::make_bundle(&dir, variant, true);
        check_bundle(&dir, variant);
    }
}
