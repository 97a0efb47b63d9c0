//! Global options shared by the workstation and every subcommand.

use std::path::{Path, PathBuf};

use crate::planners::PlannerKind;
use crate::rerun_log::RerunSink;
use crate::robots::RobotKind;

/// Options that apply to the workstation and to every subcommand.
#[derive(Debug, Clone, clap::Args)]
pub(crate) struct GlobalArgs {
    /// Data folder holding the store (store.sqlite) and episode files
    /// [default: $XDG_DATA_HOME/sadp or ~/.local/share/sadp].
    #[arg(long, global = true, env = "SADP_STORE")]
    pub(crate) store: Option<PathBuf>,
    /// Run a headless script instead of the interactive TUI.
    #[arg(long)]
    pub(crate) headless: bool,
    /// The headless script (one action per line, `#` comments).
    #[arg(long, requires = "headless")]
    pub(crate) script: Option<PathBuf>,
    /// Folder for the text of each `snapshot` in a headless script.
    #[arg(long, requires = "headless")]
    pub(crate) snapshots: Option<PathBuf>,
    /// Robot backend.
    #[arg(long, value_enum, default_value_t = RobotKind::Sim, env = "SADP_ROBOT")]
    pub(crate) robot: RobotKind,
    /// Policy bundle folder (policy.json + encoder.onnx + denoiser.onnx) [default: the bundle
    /// deployed in the data folder's store, else the shipped policies/default].
    #[arg(long, env = "SADP_POLICY")]
    pub(crate) policy: Option<PathBuf>,
    /// Planner of the workstation's instructions.
    #[arg(long, value_enum, default_value_t = PlannerKind::Builtin, env = "SADP_PLANNER")]
    pub(crate) planner: PlannerKind,
    /// Rerun sink: `off`, `spawn`, `connect` (the local viewer), `connect=URL`, `save=FILE`, or a
    /// bare `FILE.rrd`.
    #[arg(long, default_value = "off", env = "SADP_RERUN", value_parser = parse_rerun)]
    pub(crate) rerun: RerunSink,
    /// Keymap TOML overriding the defaults (see docs/OPERATOR.md).
    #[arg(long, env = "SADP_KEYMAP")]
    pub(crate) keymap: Option<PathBuf>,
    /// Scene seed of the first episode (each reset adds one).
    #[arg(long, default_value_t = 0)]
    pub(crate) seed: u64,
    /// Step limit of `run` (and the rollout pane's step budget).
    #[arg(long, default_value_t = 300)]
    pub(crate) max_steps: u32,
}

impl GlobalArgs {
    /// The data folder: `--store`, else `$XDG_DATA_HOME/sadp`, else `~/.local/share/sadp`.
    pub(crate) fn data_dir(&self) -> PathBuf {
        if let Some(dir) = &self.store {
            return dir.clone();
        }
        if let Some(xdg) = std::env::var_os("XDG_DATA_HOME").filter(|v| !v.is_empty()) {
            return PathBuf::from(xdg).join("sadp");
        }
        let home = std::env::var_os("HOME")
            .map(PathBuf::from)
            .unwrap_or_else(|| ".".into());
        home.join(".local/share/sadp")
    }

    /// The policy bundle to load: `--policy` (or `$SADP_POLICY`), else the bundle deployed in
    /// the store of the data folder (`sadp-tui` runs what the operator last deployed), else
    /// the shipped [`DEFAULT_POLICY`]. A store that does not exist yet is not created here.
    pub(crate) fn policy_dir(&self) -> PathBuf {
        if let Some(dir) = &self.policy {
            return dir.clone();
        }
        deployed_bundle(&self.data_dir()).unwrap_or_else(|| PathBuf::from(DEFAULT_POLICY))
    }
}

/// `--rerun`'s value parser.
fn parse_rerun(text: &str) -> Result<RerunSink, String> {
    RerunSink::parse(text).map_err(|e| format!("{e:#}"))
}

/// The shipped default policy bundle (relative to the workspace root).
pub(crate) const DEFAULT_POLICY: &str = "policies/default";

/// The folder of the bundle deployed in the store in `data_dir`, if there is a store and one is
/// deployed. A store that cannot be read is left to the store worker to report.
fn deployed_bundle(data_dir: &Path) -> Option<PathBuf> {
    if !data_dir.join(sadp_sessions::STORE_FILE).is_file() {
        return None;
    }
    let store = sadp_sessions::Store::open(data_dir).ok()?;
    store.deployed_bundle().ok().flatten().map(|b| b.path)
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        global: GlobalArgs,
    }

    fn global(args: &[&std::ffi::OsStr]) -> GlobalArgs {
        let argv = std::iter::once(std::ffi::OsStr::new("sadp-tui")).chain(args.iter().copied());
        Cli::parse_from(argv).global
    }

    #[test]
    fn policy_is_the_flag_else_the_deployed_bundle_else_the_default() {
        let dir = tempfile::tempdir().unwrap();
        let data = dir.path().join("data");
        let g = global(&["--store".as_ref(), data.as_os_str()]);
        // No store yet: the shipped default, and no store is created as a side effect.
        assert_eq!(g.policy_dir(), PathBuf::from(DEFAULT_POLICY));
        assert!(!data.join(sadp_sessions::STORE_FILE).exists());
        let store = sadp_sessions::Store::open(&data).unwrap();
        assert_eq!(
            g.policy_dir(),
            PathBuf::from(DEFAULT_POLICY),
            "none deployed"
        );
        let bundle = dir.path().join("b1");
        std::fs::create_dir_all(&bundle).unwrap();
        std::fs::write(bundle.join("policy.json"), b"{}").unwrap();
        store
            .register_bundle("b1", &bundle, &serde_json::json!({}))
            .unwrap();
        store.deploy_bundle("b1").unwrap();
        assert_eq!(g.policy_dir(), bundle.canonicalize().unwrap());
        let explicit = global(&[
            "--store".as_ref(),
            data.as_os_str(),
            "--policy".as_ref(),
            "elsewhere".as_ref(),
        ]);
        assert_eq!(explicit.policy_dir(), PathBuf::from("elsewhere"));
    }
}
