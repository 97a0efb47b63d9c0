//! Parity with the trainer: bundles built by `sadp-train` (synthetic set, a few fit steps,
//! `sadp-train export`) carry PyTorch reference outputs in `parity.safetensors`; the Rust runtime
//! reproduces the action chunk (‖Δ‖/‖ref‖ ≤ 1e-4, same noise) and p_t (|Δ| ≤ 1e-5), for every
//! variant; when the fixtures carry `composed` (format_version 2), the Rust composition
//! (`compose_chunk`, row-0 clamp) of the reference chunk and the observed TCP reproduces the
//! trainer's absolute poses (|Δ| ≤ 1e-5), for relative and absolute bundles. Format 3 (FiLM
//! hoisted: `film_step.onnx` at load, `film_cond` from the encoder) is what the trainer exports
//! now; formats 1 and 2 are the shipped bundles, and a shipped format-2 bundle upgraded with
//! `sadp-train upgrade-bundle` reproduces its fresh fixtures.

#![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test

mod common;

use std::path::Path;

use sadp_core::Pose;
use sadp_policy::{
    ActionKind, ActionSpace, LoadOptions, OnnxPolicy, RawInputs, RobotSpec, compose_chunk,
};
use safetensors::SafeTensors;
use safetensors::tensor::{Dtype, TensorView};

/// Largest |Δ| allowed between the trainer's `composed` poses and the Rust composition.
const COMPOSED_ATOL: f64 = 1e-5;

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

/// The observed TCP of each case: proprio [cases, n_obs, P], newest row, cols 12..19.
fn observed_tcp(proprio: &[f32], cases: usize, k: usize) -> Pose {
    let row = proprio.len() / cases;
    let newest = &proprio[(k + 1) * row - sadp_core::PROPRIO_DIM..(k + 1) * row];
    let v = |i: usize| f64::from(newest[i]);
    Pose::new([v(12), v(13), v(14)], [v(15), v(16), v(17), v(18)]).unwrap()
}

/// Composes every case's reference chunk (`action`) with its observed TCP and compares with
/// `composed` [cases, H, 8]; returns the largest |Δ|.
fn check_composed(space: &ActionSpace, st: &SafeTensors<'_>, cases: usize, what: &str) -> f64 {
    let (_, action) = tensor_f32(st, "action");
    let (_, proprio) = tensor_f32(st, "proprio");
    let (cshape, composed) = tensor_f32(st, "composed");
    assert_eq!(cshape.len(), 3, "{what}: composed is [cases, H, 8]");
    assert_eq!(
        (cshape[0], cshape[2]),
        (cases, sadp_core::ACTION_DIM),
        "{what}"
    );
    let (h, per_case) = (cshape[1], action.len() / cases);
    assert_eq!(
        per_case,
        h * space.dim(),
        "{what}: action rows of {}",
        space.dim()
    );
    let mut out = Vec::new();
    let mut worst = 0f64;
    for k in 0..cases {
        let chunk = &action[k * per_case..(k + 1) * per_case];
        compose_chunk(space, chunk, &observed_tcp(&proprio, cases, k), &mut out).unwrap();
        assert_eq!(out.len(), h);
        for (j, a) in out.iter().enumerate() {
            let want = &composed[(k * h + j) * 8..(k * h + j + 1) * 8];
            for (i, (got, w)) in a.to_array().iter().zip(want).enumerate() {
                let d = (got - f64::from(*w)).abs();
                worst = worst.max(d);
                assert!(
                    d <= COMPOSED_ATOL,
                    "{what} case {k} row {j} value {i}: {got} vs {w}"
                );
            }
        }
    }
    worst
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
    let cond_ref = st
        .names()
        .contains(&"cond")
        .then(|| tensor_f32(&st, "cond").1);
    let cond_atol = spec["tolerance"]["cond"]["atol"].as_f64().unwrap_or(1e-4) as f32;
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
        if let Some(c) = &cond_ref {
            let cn = c.len() / cases;
            assert_eq!(policy.cond().len(), cn, "{variant}: cond width");
            for (i, (a, b)) in policy.cond().iter().zip(&c[k * cn..]).enumerate() {
                assert!(
                    (a - b).abs() <= cond_atol,
                    "{variant} case {k} cond {i}: {a} vs {b}"
                );
            }
        }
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
    let m = policy.manifest();
    assert_eq!(
        st.names().contains(&"film_step"),
        m.hoisted_film(),
        "{variant}: format 3 fixtures carry the FiLM table"
    );
    let lists_composed = spec["tensors"].get("composed").is_some();
    assert!(
        lists_composed || m.format_version == 1,
        "{variant}: format_version 2 fixtures carry `composed`"
    );
    if lists_composed {
        let worst = check_composed(&m.action_space, &st, cases, variant);
        eprintln!(
            "{variant} ({}): composed worst |Δ| = {worst:e}",
            m.action_space.kind.name()
        );
    }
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
    // The trainer's default is relative actions; absolute ones too, for the composition.
    let dir = tmp.path().join("absolute");
    common::make_bundle_with(&dir, "sadp", true, Some("absolute"));
    check_bundle(&dir, "sadp");
}

fn f32_bytes(v: &[f64]) -> Vec<u8> {
    v.iter().flat_map(|&x| (x as f32).to_le_bytes()).collect()
}

/// Hand-computed fixtures in the trainer's layout (2 cases, H = 2, n_obs = 2), read through the
/// same path as a bundle's: a clamped translation chained to a rotation about z, and a pure
/// rotation about z from a tilted observed pose.
#[test]
fn composition_reproduces_hand_made_fixtures() {
    let space = ActionSpace::new(ActionKind::Relative { chained: true }, 0.02, 0.04, 1.5);
    let (h, sin, cos) = (0.5f64.sqrt(), f64::sin, f64::cos);
    // Case 0: tool down at (0.4, 0.1, 0.3); row 0 asks 0.05 m in x (clamped to 0.03), row 1
    // 0.01 m in y and 0.02 rad about z. Case 1: tool down turned 90° about z
    // ([h, h, 0, 0]); row 0 turns 0.04 rad about z (< 0.06), row 1 moves 0.005 m in z.
    let action = [
        [0.05, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0],
        [0.0, 0.01, 0.0, 0.0, 0.0, 0.02, 0.4],
        [0.0, 0.0, 0.0, 0.0, 0.0, 0.04, 0.0],
        [0.0, 0.0, 0.005, 0.0, 0.0, 0.0, 1.2],
    ]
    .concat();
    let mut proprio = vec![0.0; 2 * 2 * 20];
    for (k, tcp) in [
        [0.4, 0.1, 0.3, 1.0, 0.0, 0.0, 0.0],
        [0.5, -0.1, 0.2, h, h, 0.0, 0.0],
    ]
    .iter()
    .enumerate()
    {
        // Only the newest observation (row 1 of each case) is the reference.
        proprio[k * 40 + 20 + 12..k * 40 + 20 + 19].copy_from_slice(tcp);
        proprio[k * 40 + 12..k * 40 + 19].copy_from_slice(&[9.0, 9.0, 9.0, 0.0, 0.0, 0.0, 1.0]);
    }
    // Exp(θ ẑ) · q = [cos(θ/2) qx − sin(θ/2) qy, sin(θ/2) qx + cos(θ/2) qy, 0, 0] for q = [qx, qy, 0, 0].
    let turn = |q: [f64; 2], t: f64| {
        [
            cos(t / 2.0) * q[0] - sin(t / 2.0) * q[1],
            sin(t / 2.0) * q[0] + cos(t / 2.0) * q[1],
        ]
    };
    let c1 = turn([h, h], 0.04);
    let composed = [
        [0.43, 0.1, 0.3, 1.0, 0.0, 0.0, 0.0, 1.0],
        [0.43, 0.11, 0.3, cos(0.01), sin(0.01), 0.0, 0.0, 0.4],
        [0.5, -0.1, 0.2, c1[0], c1[1], 0.0, 0.0, 0.0],
        [0.5, -0.1, 0.205, c1[0], c1[1], 0.0, 0.0, 1.0],
    ]
    .concat();
    let (a, p, c) = (
        f32_bytes(&action),
        f32_bytes(&proprio),
        f32_bytes(&composed),
    );
    let bytes = safetensors::serialize(
        [
            (
                "action",
                TensorView::new(Dtype::F32, vec![2, 2, 7], &a).unwrap(),
            ),
            (
                "proprio",
                TensorView::new(Dtype::F32, vec![2, 2, 20], &p).unwrap(),
            ),
            (
                "composed",
                TensorView::new(Dtype::F32, vec![2, 2, 8], &c).unwrap(),
            ),
        ],
        None,
    )
    .unwrap();
    let st = SafeTensors::deserialize(&bytes).unwrap();
    let worst = check_composed(&space, &st, 2, "hand-made");
    assert!(worst <= 1e-6, "{worst:e}");
}

/// A shipped format-2 bundle (its weights.safetensors and policy.json) upgraded to format 3 by
/// `sadp-train upgrade-bundle` (into a temp folder: `policies/` is not written) reproduces its
/// fresh fixtures, composition included. The shipped bundles are format 3 now, so the source is
/// close_drawer's weights, fixtures and policy.json presented as the format-2 bundle they were
/// (format 2 and 3 hold the same weights; upgrade-bundle reads nothing else).
#[test]
fn upgraded_shipped_bundle_reproduces_its_fixtures() {
    let shipped = common::workspace().join("policies/close_drawer");
    assert!(
        shipped.join("weights.safetensors").is_file(),
        "{} has no weights.safetensors",
        shipped.display()
    );
    let tmp = tempfile::tempdir().unwrap();
    let src = tmp.path().join("close_drawer-v2");
    std::fs::create_dir(&src).unwrap();
    for f in [
        "weights.safetensors",
        "parity.safetensors",
        "parity.json",
        "encoder.onnx",
        "denoiser.onnx",
    ] {
        std::fs::copy(shipped.join(f), src.join(f)).unwrap();
    }
    let mut pj: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(shipped.join("policy.json")).unwrap())
            .unwrap();
    pj["format_version"] = 2.into();
    pj["graphs"]["denoiser"] = serde_json::json!({"file": "denoiser.onnx", "inputs": ["sample", "timestep", "cond"], "outputs": ["eps"]});
    pj["graphs"]["encoder"]["outputs"] = serde_json::json!(["cond", "continuation"]);
    if let Some(g) = pj["graphs"].as_object_mut() {
        g.remove("film_step");
    }
    std::fs::write(src.join("policy.json"), pj.to_string()).unwrap();
    let out = tmp.path().join("close_drawer");
    let (src_s, out_s) = (src.to_string_lossy(), out.to_string_lossy());
    let stdout = common::run_python(&[
        "-c",
        "import sys; sys.path.insert(0, 'train'); from sadp_train.cli import main; sys.exit(main(sys.argv[1:]))",
        "upgrade-bundle",
        &src_s,
        &out_s,
    ]);
    assert!(stdout.contains("format-3 bundle written"), "{stdout}");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("policy.json")).unwrap()).unwrap();
    assert_eq!(json["format_version"], 3);
    check_bundle(&out, json["variant"].as_str().unwrap());
}

/// Every bundle shipped under `policies/` (per-task format 2 bundles and the multi-task v1 one)
/// reproduces its own fixtures, composition included.
#[test]
fn shipped_bundles_reproduce_their_fixtures() {
    let root = common::workspace().join("policies");
    let mut dirs: Vec<_> = std::fs::read_dir(&root)
        .map(|rd| rd.flatten().map(|e| e.path()).collect())
        .unwrap_or_default();
    dirs.retain(|d: &std::path::PathBuf| d.join("parity.safetensors").is_file());
    dirs.sort();
    if dirs.is_empty() {
        eprintln!("skipped: no shipped bundle under {}", root.display());
        return;
    }
    for dir in dirs {
        let json: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("policy.json")).unwrap())
                .unwrap();
        let variant = json["variant"].as_str().unwrap().to_owned();
        eprintln!("{}:", dir.display());
        check_bundle(&dir, &variant);
    }
}
