//! The Rust DDIM sampler against diffusers' DDIMScheduler (reference values generated here by
//! `policy/scripts/ddim_reference.py` in the venv; diffusers is in requirements.txt).

#![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test

mod common;

use sadp_policy::{Ddim, DdimConfig};

fn f32s(v: &serde_json::Value) -> Vec<f32> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap() as f32)
        .collect()
}

#[test]
fn matches_diffusers_ddim_scheduler() {
    let out = common::run_python(&["policy/scripts/ddim_reference.py"]);
    let r: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    let d = Ddim::new(DdimConfig::default()).unwrap();

    let acp = f32s(&r["alphas_cumprod"]);
    assert_eq!(acp.len(), 100);
    for (i, (a, b)) in d.alphas_cumprod().iter().zip(&acp).enumerate() {
        assert!(
            (a - b).abs() <= 1e-6 * b.abs().max(1e-3),
            "alphas_cumprod[{i}]: {a} vs diffusers {b}"
        );
    }
    let ts: Vec<i64> = r["timesteps"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| t.as_i64().unwrap())
        .collect();
    assert_eq!(d.timesteps(), ts.as_slice());

    // Step with diffusers' own alphas so the comparison isolates the step formula, then with ours.
    for ddim in [
        Ddim::with_alphas_cumprod(DdimConfig::default(), acp.clone()).unwrap(),
        d,
    ] {
        let mut x = f32s(&r["sample"]);
        for (k, &t) in ts.iter().enumerate() {
            let eps = f32s(&r["eps"][k]);
            ddim.step(&eps, t, &mut x);
            let want = f32s(&r["trajectory"][k]);
            for (i, (a, b)) in x.iter().zip(&want).enumerate() {
                assert!(
                    (a - b).abs() <= 2e-6 * (1.0 + b.abs()),
                    "step {k} (t {t}) value {i}: {a} vs diffusers {b}"
                );
            }
        }
        // The last step (alpha_prev = 1) returns the clipped x0.
        assert!(x.iter().all(|v| v.abs() <= 1.0), "{x:?}");
    }
}
