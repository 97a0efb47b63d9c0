//! A wrong bundle is refused with one clear line naming what is wrong (issue 5 acceptance):
//! missing file, an action dimension that does not fit the bundle's action kind, text dim
//! mismatch, corrupted ONNX; and a missing ONNX Runtime library.

#![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test

mod common;

use std::path::Path;
use std::sync::Arc;

use sadp_core::{HashTestEncoder, TextEncoder};
use sadp_policy::{LoadOptions, OnnxPolicy, Policy, PolicyError, RobotSpec, resolve_dylib};

fn options() -> LoadOptions {
    LoadOptions::default().with_ort_dylib(common::ort_dylib())
}

fn load(dir: &Path, text: Option<Arc<dyn TextEncoder>>) -> Result<OnnxPolicy, PolicyError> {
    OnnxPolicy::load(dir, &RobotSpec::new("sim"), text, &options())
}

fn one_line_error(dir: &Path, text: Option<Arc<dyn TextEncoder>>) -> String {
    let err = load(dir, text).unwrap_err().to_string();
    assert!(!err.contains('\n'), "one line: {err}");
    err
}

fn edit_json(dir: &Path, f: impl FnOnce(&mut serde_json::Value)) {
    let path = dir.join("policy.json");
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    f(&mut v);
    std::fs::write(&path, serde_json::to_string(&v).unwrap()).unwrap();
}

#[test]
fn good_bundle_loads_with_info_and_hash() {
    let p = load(common::tiny_bundle(), None).unwrap();
    let info = p.info();
    assert_eq!(info.variant.name(), "sadp");
    assert_eq!(
        (info.n_obs, info.horizon, info.proprio_dim, info.action_dim),
        (2, 4, 20, info.action_space.kind.dim())
    );
    assert!(info.action_space.step_limit_m() > 0.0);
    // The trainer ships the held-out gate's best tau (provenance.tau_choice), else 0.2.
    assert_eq!(info.tau, p.manifest().tau);
    assert!(info.tau > 0.0 && info.tau < 1.0, "{}", info.tau);
    assert_eq!(info.bundle_hash.len(), 64);
    assert_eq!(info.policy_ref().hash, info.bundle_hash);
    assert_eq!(info.text_encoder.id, "synthetic-random");
}

#[test]
fn missing_files_are_named() {
    let tmp = tempfile::tempdir().unwrap();
    for name in [
        "policy.json",
        "encoder.onnx",
        "film_step.onnx",
        "denoiser.onnx",
    ] {
        let dir = tmp.path().join(name);
        common::copy_bundle(common::tiny_bundle(), &dir);
        std::fs::remove_file(dir.join(name)).unwrap();
        let err = one_line_error(&dir, None);
        assert!(err.contains(name) && err.contains("missing"), "{err}");
    }
    let err = one_line_error(&tmp.path().join("nowhere"), None);
    assert!(err.contains("nowhere"), "{err}");
}

#[test]
fn an_action_dim_that_does_not_fit_the_kind_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    common::copy_bundle(common::tiny_bundle(), tmp.path());
    let mut want = (0, 0);
    edit_json(tmp.path(), |v| {
        let dim = v["dims"]["action"].as_u64().unwrap();
        // 7 for an absolute (8) bundle, 8 for a relative (7) one.
        let wrong = 15 - dim;
        want = (dim, wrong);
        v["dims"]["action"] = wrong.into();
        for k in ["min", "max"] {
            let a = v["normaliser"]["action"][k].as_array_mut().unwrap();
            a.resize(wrong as usize, 0.0.into());
        }
    });
    let err = one_line_error(tmp.path(), None);
    assert!(
        err.contains("policy.json")
            && err.contains("`dims.action`")
            && err.contains(&format!("expected {}", want.0))
            && err.contains(&format!("found {}", want.1)),
        "{err}"
    );
}

#[test]
fn text_encoder_mismatch_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    common::copy_bundle(common::tiny_bundle(), tmp.path());
    let err = one_line_error(tmp.path(), Some(Arc::new(HashTestEncoder::new(512))));
    assert!(
        err.contains("text_encoder.dim") && err.contains("384") && err.contains("512"),
        "{err}"
    );
    let err = one_line_error(tmp.path(), Some(Arc::new(HashTestEncoder::new(384))));
    assert!(
        err.contains("text_encoder.id") && err.contains("synthetic-random"),
        "{err}"
    );
}

#[test]
fn corrupted_onnx_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    common::copy_bundle(common::tiny_bundle(), tmp.path());
    let path = tmp.path().join("denoiser.onnx");
    let mut bytes = std::fs::read(&path).unwrap();
    bytes.truncate(bytes.len() / 3);
    bytes.extend_from_slice(b"garbage");
    std::fs::write(&path, bytes).unwrap();
    let err = one_line_error(tmp.path(), None);
    assert!(
        err.contains("denoiser.onnx") && err.contains("not a usable ONNX graph"),
        "{err}"
    );
}

#[test]
fn bad_fields_are_named() {
    let tmp = tempfile::tempdir().unwrap();
    common::copy_bundle(common::tiny_bundle(), tmp.path());
    edit_json(tmp.path(), |v| v["variant"] = "tarad".into());
    let err = one_line_error(tmp.path(), None);
    assert!(err.contains("variant") && err.contains("tarad"), "{err}");
    common::copy_bundle(common::tiny_bundle(), tmp.path());
    edit_json(tmp.path(), |v| {
        v["scheduler"]["prediction_type"] = "sample".into()
    });
    let err = one_line_error(tmp.path(), None);
    assert!(err.contains("scheduler.prediction_type"), "{err}");
    common::copy_bundle(common::tiny_bundle(), tmp.path());
    edit_json(tmp.path(), |v| v["dims"]["proprio"] = 29.into());
    let err = one_line_error(tmp.path(), None);
    assert!(
        err.contains("normaliser.proprio") || err.contains("dims.proprio"),
        "{err}"
    );
}

/// A format-3 bundle whose graphs are a format-2 contract (or the reverse) is refused naming the
/// graph and the input it lacks; a format newer than the runtime's is refused naming the field.
#[test]
fn graphs_that_do_not_fit_the_format_are_refused() {
    let tmp = tempfile::tempdir().unwrap();
    common::copy_bundle(common::tiny_bundle(), tmp.path());
    edit_json(tmp.path(), |v| v["format_version"] = 2.into());
    let err = one_line_error(tmp.path(), None);
    assert!(
        err.contains("denoiser.onnx") && err.contains("\"timestep\" missing"),
        "{err}"
    );
    common::copy_bundle(common::tiny_bundle(), tmp.path());
    // The encoder of a format-3 bundle swapped for one without film_cond.
    std::fs::copy(
        tmp.path().join("film_step.onnx"),
        tmp.path().join("encoder.onnx"),
    )
    .unwrap();
    let err = one_line_error(tmp.path(), None);
    assert!(
        err.contains("encoder.onnx") && err.contains("missing"),
        "{err}"
    );
    common::copy_bundle(common::tiny_bundle(), tmp.path());
    edit_json(tmp.path(), |v| v["format_version"] = 4.into());
    let err = one_line_error(tmp.path(), None);
    assert!(
        err.contains("`format_version`") && err.contains("newer sadp-tui"),
        "{err}"
    );
}

#[test]
fn missing_onnx_runtime_library_is_one_line() {
    let err = resolve_dylib(Some(Path::new("/nonexistent/libonnxruntime.so")))
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("/nonexistent/libonnxruntime.so") && err.contains("ORT_DYLIB_PATH"),
        "{err}"
    );
    assert!(!err.contains('\n'));
}
