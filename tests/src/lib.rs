//! End-to-end tests live in `tests/tests/*.rs`; this library holds their shared helpers: the
//! `sadp-tui` and `sadp-ursim` binaries (built once by the test command, found through
//! [`BINS_VAR`]), running headless scripts in a
//! fresh data folder, the emulator and its control port ([`ursim`]) and tmux ([`tmux`]).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

pub mod tmux;
pub mod ursim;

/// The workspace root (the folder holding the root Cargo.toml).
pub fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_else(|| PathBuf::from(".."))
}

/// The variable naming the folder that holds the workspace's built binaries and examples
/// (`target/debug`): `make test` sets it after `cargo test --workspace` has built everything once.
/// No test builds anything itself.
pub const BINS_VAR: &str = "SADP_TEST_BINS";

/// What to run when the binaries are not there.
const HOW: &str = "run `make test` (or `cargo test --workspace --no-run` and then \
                   SADP_TEST_BINS=target/debug cargo test --workspace)";

/// A binary of the workspace (`sadp-tui`, `sadp-ursim`) or an example (`examples/NAME`) from
/// [`BINS_VAR`]'s folder; a missing variable or file is a failure that names the command to run.
pub fn workspace_bin(name: &str) -> PathBuf {
    let Some(dir) = std::env::var_os(BINS_VAR) else {
        panic!("{BINS_VAR} is not set: the end-to-end tests run the built binaries; {HOW}");
    };
    let dir = PathBuf::from(dir);
    let dir = if dir.is_relative() {
        workspace_root().join(dir)
    } else {
        dir
    };
    let path = dir.join(name);
    assert!(path.is_file(), "{} is not built: {HOW}", path.display());
    path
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

    /// `sadp-tui --store DATA` with nothing taken from the environment that chooses assets, a
    /// policy, a store, a robot, Rerun or the log filter; the caller adds arguments (and a folder
    /// to run in) and runs it.
    pub fn tui(&self) -> Command {
        let mut cmd = Command::new(sadp_tui());
        cmd.arg("--store").arg(self.data());
        for var in [
            "SADP_ASSETS",
            "SADP_POLICY",
            "SADP_STORE",
            "SADP_ROBOT",
            "SADP_RERUN",
            "RUST_LOG",
        ] {
            cmd.env_remove(var);
        }
        cmd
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
