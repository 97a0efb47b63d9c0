//! The sidecars' Python interpreter when the caller configures none.

use std::path::{Path, PathBuf};

/// Environment variable naming the Python interpreter of the sidecars.
pub const PYTHON_ENV: &str = "SADP_PYTHON";

/// `$SADP_PYTHON`, else the `.venv/bin/python` of the workspace this crate was built in
/// (`make setup`), else `python3` on PATH. Never the working directory, never a search upward;
/// an installed `sadp-tui` passes its own install-relative interpreter instead.
pub fn default_python() -> PathBuf {
    if let Some(p) = std::env::var_os(PYTHON_ENV).filter(|v| !v.is_empty()) {
        return PathBuf::from(p);
    }
    let built = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../.venv/bin/python");
    if built.is_file() {
        built
    } else {
        PathBuf::from("python3")
    }
}
