//! Shared helpers of the policy integration tests: workspace paths, the ONNX Runtime library and
//! the venv's Python (tests that need model files or Python say so when they are missing).
#![allow(dead_code, unreachable_pub)]
#![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test

use std::path::{Path, PathBuf};
use std::process::Command;

pub fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// `ORT_DYLIB_PATH`, or the venv's onnxruntime library (what the Makefile exports).
pub fn ort_dylib() -> PathBuf {
    std::env::var_os("ORT_DYLIB_PATH")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            workspace().join(
                ".venv/lib/python3.11/site-packages/onnxruntime/capi/libonnxruntime.so.1.31.1",
            )
        })
}

pub fn python() -> PathBuf {
    workspace().join(".venv/bin/python")
}

/// The exported text encoder (`make setup` writes it).
pub fn text_encoder_dir() -> PathBuf {
    let dir = workspace().join("models/text-encoder");
    assert!(
        dir.join("encoder.json").is_file(),
        "{} missing: run `make setup` (python -m sadp_train export-text-encoder --out models/text-encoder)",
        dir.display()
    );
    dir
}

/// Runs the venv's Python with `args` in the workspace root; panics with its stderr on failure.
pub fn run_python(args: &[&str]) -> String {
    let out = Command::new(python())
        .args(args)
        .current_dir(workspace())
        .env("HF_HUB_OFFLINE", "1")
        .env("TRANSFORMERS_OFFLINE", "1")
        .output()
        .unwrap_or_else(|e| panic!("{}: {e} (run `make setup`)", python().display()));
    assert!(
        out.status.success(),
        "python {args:?} failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// Builds a bundle with the trainer's pipeline (`policy/scripts/make_bundle.py`) into `out`.
pub fn make_bundle(out: &Path, variant: &str, tiny: bool) {
    make_bundle_with(out, variant, tiny, None);
}

/// [`make_bundle`] with `sadp-train fit --actions KIND` (`None`: the trainer's default).
pub fn make_bundle_with(out: &Path, variant: &str, tiny: bool, actions: Option<&str>) {
    let out_s = out.to_string_lossy().into_owned();
    let mut args = vec![
        "policy/scripts/make_bundle.py",
        "--out",
        &out_s,
        "--variant",
        variant,
    ];
    if tiny {
        args.push("--tiny");
    }
    if let Some(kind) = actions {
        args.extend(["--actions", kind]);
    }
    run_python(&args);
    assert!(
        out.join("policy.json").is_file(),
        "{} has no policy.json",
        out.display()
    );
}

/// A tiny `sadp` bundle shared by the tests of one test binary (built once, in a temp dir).
pub fn tiny_bundle() -> &'static Path {
    use std::sync::OnceLock;
    static DIR: OnceLock<tempfile::TempDir> = OnceLock::new();
    let dir = DIR.get_or_init(|| {
        let d = tempfile::tempdir().unwrap();
        make_bundle(&d.path().join("bundle"), "sadp", true);
        d
    });
    Box::leak(dir.path().join("bundle").into_boxed_path())
}

/// Copies a bundle folder (to corrupt the copy).
pub fn copy_bundle(src: &Path, dst: &Path) {
    std::fs::create_dir_all(dst).unwrap();
    for e in std::fs::read_dir(src).unwrap() {
        let e = e.unwrap();
        std::fs::copy(e.path(), dst.join(e.file_name())).unwrap();
    }
}
