//! Global options shared by the workstation and every subcommand.

use std::path::PathBuf;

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
    /// Robot backend: `sim` (in-process simulator), `ur5e` (RTDE; `sadp-ursim` on loopback) or
    /// `kinematic` (no physics: the TCP follows each reachable target; for scripts and tests).
    #[arg(long, default_value = "sim", env = "SADP_ROBOT")]
    pub(crate) robot: String,
    /// Policy bundle folder (policy.json + encoder.onnx + denoiser.onnx).
    #[arg(long, default_value = "policies/default", env = "SADP_POLICY")]
    pub(crate) policy: PathBuf,
    /// Planner: `builtin` (embedded) or `llm` (SADP_LLM_URL, SADP_LLM_MODEL, OPENAI_API_KEY).
    #[arg(long, default_value = "builtin", env = "SADP_PLANNER")]
    pub(crate) planner: String,
    /// Rerun sink: `off`, `spawn`, `connect`, `connect=URL`, `save=FILE` (or a `FILE.rrd`).
    #[arg(long, default_value = "off", env = "SADP_RERUN")]
    pub(crate) rerun: String,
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
}
