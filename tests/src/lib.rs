//! End-to-end tests live in `tests/tests/*.rs`; this library holds their shared helpers: the
//! `sadp-tui` and `sadp-ursim` binaries (built once per test run), running headless scripts in a
//! fresh data folder, the emulator and its control port ([`ursim`]) and tmux ([`tmux`]).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

pub mod tmux;
pub mod ursim;

/// The workspace root (the folder holding the root Cargo.toml).
pub fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_else(|| PathBuf::from(".."))
}

/// The command that builds every binary, test and example of the workspace: the same selection
/// as the test command itself (`cargo test --workspace`), so cargo resolves the same features and
/// finds everything fresh (`sadp-tui` and `sadp-ursim` are built for their crates' integration
/// tests). A narrower `cargo build -p sadp-tui` resolves other features and compiles much of the
/// dependency tree a second time (15 minutes on a 2-core CI machine). The Python tests build with
/// the same command (`tests/python/workspace_build.py`).
pub const BUILD_ALL: [&str; 3] = ["test", "--workspace", "--no-run"];

/// A binary of the workspace (`sadp-tui`, `sadp-ursim`), built with [`BUILD_ALL`] the first time
/// one is asked for in this process.
pub fn workspace_bin(name: &str) -> PathBuf {
    static BUILT: OnceLock<PathBuf> = OnceLock::new();
    let target = BUILT.get_or_init(|| {
        let root = workspace_root();
        let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
        let mut build = Command::new(cargo);
        build.args(BUILD_ALL).current_dir(&root);
        // `cargo test` runs this process with the package's variables (CARGO_MANIFEST_DIR,
        // CARGO_PKG_NAME, …). Build scripts that watch them (ring's: `rerun-if-env-changed`)
        // would see them changed from the outer build and rerun, and everything above them
        // would be rebuilt, back and forth between the two builds.
        for (key, _) in std::env::vars_os() {
            let key = key.to_string_lossy();
            if key == "OUT_DIR"
                || key.starts_with("CARGO_PKG_")
                || key.starts_with("CARGO_BIN_")
                || key.starts_with("CARGO_MANIFEST_")
                || matches!(
                    &*key,
                    "CARGO_CRATE_NAME" | "CARGO_PRIMARY_PACKAGE" | "CARGO_TARGET_TMPDIR"
                )
            {
                build.env_remove(&*key);
            }
        }
        let status = build.status();
        assert!(
            status.is_ok_and(|s| s.success()),
            "cargo {} failed",
            BUILD_ALL.join(" ")
        );
        std::env::var_os("CARGO_TARGET_DIR")
            .map(PathBuf::from)
            .unwrap_or_else(|| root.join("target"))
    });
    target.join("debug").join(name)
}

/// The `sadp-tui` binary (see [`workspace_bin`]).
pub fn sadp_tui() -> PathBuf {
    workspace_bin("sadp-tui")
}

/// The `sadp-ursim` binary (see [`workspace_bin`]).
pub fn sadp_ursim() -> PathBuf {
    workspace_bin("sadp-ursim")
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
            // These flows use scripted steps; the shipped policies must not change them. A test
            // that wants a policy passes its own `--policy`.
            .args(if extra.contains(&"--policy") {
                None
            } else {
                Some("--no-policy")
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
