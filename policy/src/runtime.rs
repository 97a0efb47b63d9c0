//! The process-wide ONNX Runtime environment, loaded dynamically from `libonnxruntime.so`.
//!
//! `ort` allows one environment per process, so it is created once and shared by every session
//! (text encoder, bundle graphs). The library path comes from the caller (configured or
//! install-relative), from `ORT_DYLIB_PATH`, or from the build tree's `.venv` ([`resolve_dylib`]).

use std::path::{Path, PathBuf};
use std::sync::{Mutex, OnceLock};

use ort::environment::Environment;
use ort::session::Session;
use ort::session::builder::GraphOptimizationLevel;

use crate::PolicyError;
use crate::error::one_line;

/// Environment variable naming the ONNX Runtime shared library.
pub const ORT_DYLIB_ENV: &str = "ORT_DYLIB_PATH";

static ENV: OnceLock<Environment> = OnceLock::new();
static INIT: Mutex<()> = Mutex::new(());

/// How sessions are built: threads and graph optimisation.
#[derive(Debug, Clone, PartialEq, Eq)]
#[non_exhaustive]
pub struct SessionOptions {
    /// Intra-op threads per session (default 1: the control loop runs beside a simulator).
    pub intra_threads: usize,
    /// ONNX Runtime graph optimisation: 0 disable, 1 basic, 2 extended, 3 all (layout).
    pub optimization_level: u8,
}

impl Default for SessionOptions {
    fn default() -> Self {
        Self {
            intra_threads: 1,
            optimization_level: 3,
        }
    }
}

impl SessionOptions {
    /// Options with `intra_threads` threads and full graph optimisation.
    pub fn with_threads(intra_threads: usize) -> Self {
        Self {
            intra_threads: intra_threads.max(1),
            ..Self::default()
        }
    }
}

impl SessionOptions {
    /// Sets the graph optimisation level (0 disable … 3 all).
    pub fn with_optimization_level(mut self, level: u8) -> Self {
        self.optimization_level = level;
        self
    }
}

/// Resolves the library path: `explicit` (the caller's configured or install-relative path)
/// first, then `ORT_DYLIB_PATH`, then the wheel that `make setup` installs in the `.venv` of the
/// workspace this crate was built in. Never the working directory, never a search upward.
pub fn resolve_dylib(explicit: Option<&Path>) -> Result<PathBuf, PolicyError> {
    let from_env = || {
        std::env::var_os(ORT_DYLIB_ENV)
            .filter(|p| !p.is_empty())
            .map(PathBuf::from)
    };
    let built_in = || venv_dylib(&Path::new(env!("CARGO_MANIFEST_DIR")).join(".."));
    let Some(path) = explicit
        .map(Path::to_path_buf)
        .or_else(from_env)
        .or_else(built_in)
    else {
        return Err(PolicyError::Runtime(format!(
            "libonnxruntime not found: set {ORT_DYLIB_ENV} (e.g. .venv/lib/python3.11/site-packages/onnxruntime/capi/libonnxruntime.so.1.31.1, installed by `make setup`)"
        )));
    };
    if !path.is_file() {
        return Err(PolicyError::Runtime(format!(
            "{} does not exist (run `make setup`, or point {ORT_DYLIB_ENV} at libonnxruntime.so)",
            path.display()
        )));
    }
    Ok(path)
}

/// `libonnxruntime.so*` of the onnxruntime wheel in `root/.venv` (the newest name when there
/// are several), if there is one.
pub fn venv_dylib(root: &Path) -> Option<PathBuf> {
    let pythons = std::fs::read_dir(root.join(".venv/lib")).ok()?;
    pythons.flatten().find_map(|py| {
        let capi = py.path().join("site-packages/onnxruntime/capi");
        let mut libs: Vec<PathBuf> = std::fs::read_dir(&capi)
            .ok()?
            .flatten()
            .map(|e| e.path())
            .filter(|p| {
                p.file_name()
                    .and_then(|n| n.to_str())
                    .is_some_and(|n| n.starts_with("libonnxruntime.so"))
            })
            .collect();
        libs.sort();
        libs.pop()
    })
}

/// The shared environment, initialised on first use from `explicit` or `ORT_DYLIB_PATH`.
pub fn environment(explicit: Option<&Path>) -> Result<&'static Environment, PolicyError> {
    if let Some(env) = ENV.get() {
        return Ok(env);
    }
    let _guard = INIT
        .lock()
        .map_err(|_| PolicyError::Runtime("init lock poisoned".into()))?;
    if let Some(env) = ENV.get() {
        return Ok(env);
    }
    let path = resolve_dylib(explicit)?;
    let builder = ort::init_from(&path).map_err(|e| {
        PolicyError::Runtime(format!("{}: {}", path.display(), one_line(&e.to_string())))
    })?;
    let env = builder
        .with_name("sadp")
        .build()
        .map_err(|e| PolicyError::Runtime(one_line(&e.to_string())))?;
    Ok(ENV.get_or_init(|| env))
}

/// Loads one ONNX graph with `options`; a missing or corrupted file is a one-line error.
pub(crate) fn load_session(
    env: &Environment,
    path: &Path,
    options: &SessionOptions,
) -> Result<Session, PolicyError> {
    if !path.is_file() {
        return Err(PolicyError::File {
            path: path.to_path_buf(),
            reason: "missing".into(),
        });
    }
    let graph_err = |e: &dyn std::fmt::Display| PolicyError::Graph {
        path: path.to_path_buf(),
        reason: one_line(&e.to_string()),
    };
    let level = match options.optimization_level {
        0 => GraphOptimizationLevel::Disable,
        1 => GraphOptimizationLevel::Level1,
        2 => GraphOptimizationLevel::Level2,
        _ => GraphOptimizationLevel::All,
    };
    let mut builder = Session::builder(env)
        .map_err(|e| graph_err(&e))?
        .with_optimization_level(level)
        .map_err(|e| graph_err(&e))?
        .with_intra_threads(options.intra_threads.max(1))
        .map_err(|e| graph_err(&e))?
        .with_inter_threads(1)
        .map_err(|e| graph_err(&e))?;
    builder.commit_from_file(path).map_err(|e| graph_err(&e))
}
