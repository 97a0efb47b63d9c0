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
