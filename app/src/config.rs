//! Global options shared by the workstation and every subcommand.

use std::path::PathBuf;

use crate::planners::PlannerKind;
use crate::policy_choice::{POLICIES_DIR, PolicySource};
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
    /// Policy bundle folder (policy.json + encoder.onnx + denoiser.onnx) for every task
    /// [default: per planned task, the bundle deployed in the store when trained for it, else
    /// policies/<task>, else the multi-task policies/default].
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

    /// Where the bundle of a task comes from (`--policy`, the store, `policies/`); None with
    /// `--no-policy`. The choice itself waits for the task: [`crate::policy_choice::choose`].
    pub(crate) fn policy_source(&self) -> Option<PolicySource> {
        (!self.no_policy).then(|| PolicySource {
            explicit: self.policy.clone(),
            data_dir: self.data_dir(),
            root: PathBuf::from(POLICIES_DIR),
        })
    }
}

/// `--rerun`'s value parser.
fn parse_rerun(text: &str) -> Result<RerunSink, String> {
    RerunSink::parse(text).map_err(|e| format!("{e:#}"))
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
    fn policy_source_is_the_flag_the_store_and_the_shipped_folder() {
        let g = global(&["--store".as_ref(), "d".as_ref()]);
        assert_eq!(
            g.policy_source(),
            Some(PolicySource {
                explicit: None,
                data_dir: "d".into(),
                root: POLICIES_DIR.into()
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
