//! End-to-end tests live in `tests/tests/*.rs`; this library holds their shared helpers: the
//! `sadp-tui` binary (built once per test run) and running headless scripts in a fresh data folder.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

/// The workspace root (the folder holding the root Cargo.toml).
pub fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_else(|| PathBuf::from(".."))
}

/// The `sadp-tui` binary, built with `cargo build -p sadp-tui` the first time it is asked for.
pub fn sadp_tui() -> PathBuf {
    static BIN: OnceLock<PathBuf> = OnceLock::new();
    BIN.get_or_init(|| {
        let root = workspace_root();
        let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
        let status = Command::new(cargo)
            .args(["build", "-p", "sadp-tui", "--bin", "sadp-tui"])
            .current_dir(&root)
            .status();
        assert!(
            status.is_ok_and(|s| s.success()),
            "cargo build -p sadp-tui failed"
        );
        let target = std::env::var_os("CARGO_TARGET_DIR")
            .map(PathBuf::from)
            .unwrap_or_else(|| root.join("target"));
        target.join("debug").join("sadp-tui")
    })
    .clone()
}

/// A fresh data folder and a place for scripts and snapshots.
pub struct Workspace {
    pub dir: tempfile::TempDir,
}

impl Workspace {
    pub fn new() -> Self {
        Self {
            dir: tempfile::tempdir().expect("temp dir"),
        }
    }

    /// The data folder passed as `--store`.
    pub fn data(&self) -> PathBuf {
        self.dir.path().join("data")
    }

    /// Where snapshots go.
    pub fn snapshots(&self) -> PathBuf {
        self.dir.path().join("snapshots")
    }

    /// Writes `script` and runs it headless with extra arguments; returns the process output.
    /// The robot is `$SADP_E2E_ROBOT`, by default `sim` (`kinematic` also works: these tests check
    /// the workstation's flows and files, not manipulation).
    pub fn run_script(&self, name: &str, script: &str, extra: &[&str]) -> Output {
        let robot = std::env::var("SADP_E2E_ROBOT").unwrap_or_else(|_| "sim".into());
        let path = self.dir.path().join(format!("{name}.script"));
        std::fs::write(&path, script).expect("write script");
        Command::new(sadp_tui())
            .arg("--store")
            .arg(self.data())
            .arg("--headless")
            .arg("--script")
            .arg(&path)
            .arg("--snapshots")
            .arg(self.snapshots())
            .arg("--robot")
            .arg(robot)
            // These flows use scripted steps; the shipped policy (policies/default) must not
            // change them. A test that wants a policy passes its own `--policy`.
            .args(if extra.contains(&"--policy") {
                vec![]
            } else {
                vec![
                    "--policy".to_owned(),
                    self.dir.path().join("no-policy").display().to_string(),
                ]
            })
            .args(extra)
            .current_dir(workspace_root())
            .output()
            .expect("run sadp-tui")
    }

    /// The episode files in the data folder, oldest first.
    pub fn episode_files(&self) -> Vec<PathBuf> {
        let mut files: Vec<PathBuf> = std::fs::read_dir(self.data().join("episodes"))
            .map(|rd| {
                rd.filter_map(|e| e.ok().map(|e| e.path()))
                    .filter(|p| p.extension().is_some_and(|x| x == "mcap"))
                    .collect()
            })
            .unwrap_or_default();
        files.sort();
        files
    }

    /// A snapshot's text.
    pub fn snapshot(&self, name: &str) -> String {
        std::fs::read_to_string(self.snapshots().join(format!("{name}.txt")))
            .unwrap_or_else(|e| panic!("snapshot {name}: {e}"))
    }
}

impl Default for Workspace {
    fn default() -> Self {
        Self::new()
    }
}

/// Panics with stdout and stderr unless the process succeeded.
pub fn assert_ok(out: &Output) {
    assert!(
        out.status.success(),
        "sadp-tui failed ({}):\nstdout:\n{}\nstderr:\n{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}
