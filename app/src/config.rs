//! Global options shared by the workstation and every subcommand.

use std::path::PathBuf;

use crate::assets::{ASSETS_ENV, Assets};
use crate::planners::PlannerKind;
use crate::policy_choice::PolicySource;
use crate::rerun_log::RerunSink;
use crate::robots::RobotKind;

/// Options that apply to the workstation and to every subcommand.
#[derive(Debug, Clone, clap::Args)]
pub(crate) struct GlobalArgs {
    /// Data folder holding the store (store.sqlite) and episode files
    /// [default: $XDG_DATA_HOME/sadp or ~/.local/share/sadp].
    #[arg(long, global = true, env = "SADP_STORE")]
    pub(crate) store: Option<PathBuf>,
    /// Folder searched first for the shipped assets (policies/, models/text-encoder, .venv)
    /// [then <exe>/../share/sadp, the source tree of this build, the data folder; never the
    /// working directory].
    #[arg(long, global = true, env = ASSETS_ENV, value_name = "DIR")]
    pub(crate) assets: Option<PathBuf>,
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
    /// Policy bundle folder (policy.json + encoder.onnx + denoiser.onnx) for every task
    /// [default: per planned task, the bundle deployed in the store when trained for it, else
    /// the assets' policies/<task>, else the multi-task policies/default].
    #[arg(long, env = "SADP_POLICY")]
    pub(crate) policy: Option<PathBuf>,
    /// Load no policy (wins over --policy): rollout steps are scripted holds (the robot keeps
    /// its pose).
    #[arg(long)]
    pub(crate) no_policy: bool,
    /// Planner of the workstation's instructions.
    #[arg(long, value_enum, default_value_t = PlannerKind::Builtin, env = "SADP_PLANNER")]
    pub(crate) planner: PlannerKind,
    /// Rerun sink: `off`, `spawn`, `connect` (the local viewer), `connect=URL`, `save=FILE`, or a
    /// bare `FILE.rrd`.
    #[arg(
        long,
        default_value = "off",
        env = "SADP_RERUN",
        value_name = "off|spawn|connect[=URL]|save=FILE",
        value_parser = parse_rerun
    )]
    pub(crate) rerun: RerunSink,
    /// Keymap TOML overriding the defaults [default: $XDG_CONFIG_HOME/sadp/keymap.toml when it
    /// exists] (see docs/OPERATOR.md).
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
    /// The data folder: `--store`, else [`default_data_dir`].
    pub(crate) fn data_dir(&self) -> PathBuf {
        self.store.clone().unwrap_or_else(default_data_dir)
    }

    /// The asset roots of this command line ([`crate::assets`]).
    pub(crate) fn assets(&self) -> Assets {
        Assets::locate(self.assets.as_deref(), &self.data_dir())
    }

    /// Where the bundle of a task comes from (`--policy`, the store, the assets' `policies/`);
    /// None with `--no-policy`. The choice itself waits for the task:
    /// [`crate::policy_choice::choose`].
    pub(crate) fn policy_source(&self) -> Option<PolicySource> {
        (!self.no_policy).then(|| PolicySource {
            explicit: self.policy.clone(),
            data_dir: self.data_dir(),
            root: self.assets().policies(),
        })
    }
}

/// `$XDG_DATA_HOME/sadp`, else `~/.local/share/sadp` (the XDG default).
pub(crate) fn default_data_dir() -> PathBuf {
    xdg_dir("XDG_DATA_HOME", ".local/share")
}

/// `$XDG_CONFIG_HOME/sadp`, else `~/.config/sadp`.
pub(crate) fn config_dir() -> PathBuf {
    xdg_dir("XDG_CONFIG_HOME", ".config")
}

fn xdg_dir(var: &str, home_default: &str) -> PathBuf {
    if let Some(xdg) = std::env::var_os(var).filter(|v| !v.is_empty()) {
        return PathBuf::from(xdg).join("sadp");
    }
    let home = std::env::var_os("HOME")
        .map(PathBuf::from)
        .unwrap_or_else(|| ".".into());
    home.join(home_default).join("sadp")
}

/// `--rerun`'s value parser.
fn parse_rerun(text: &str) -> Result<RerunSink, String> {
    RerunSink::parse(text).map_err(|e| format!("{e:#}"))
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        global: GlobalArgs,
    }

    /// The global options of `sadp-tui ARGS…`.
    pub(crate) fn global(args: &[&std::ffi::OsStr]) -> GlobalArgs {
        let argv = std::iter::once(std::ffi::OsStr::new("sadp-tui")).chain(args.iter().copied());
        Cli::parse_from(argv).global
    }

    #[test]
    fn policy_source_is_the_flag_the_store_and_the_shipped_folder() {
        let t = tempfile::tempdir().expect("tmp");
        let assets = t.path().join("assets");
        std::fs::create_dir_all(assets.join("policies")).expect("policies/");
        let g = global(&[
            "--store".as_ref(),
            "d".as_ref(),
            "--assets".as_ref(),
            assets.as_os_str(),
        ]);
        assert_eq!(
            g.policy_source(),
            Some(PolicySource {
                explicit: None,
                data_dir: "d".into(),
                root: assets.join("policies"),
            })
        );
        let g = global(&["--policy".as_ref(), "elsewhere".as_ref()]);
        assert_eq!(
            g.policy_source().and_then(|s| s.explicit),
            Some(PathBuf::from("elsewhere"))
        );
        assert_eq!(global(&["--no-policy".as_ref()]).policy_source(), None);
    }
}
