//! `sadp-tui` with no subcommand: the interactive TUI or a headless script. Not built yet (issue 8).

use crate::config::GlobalArgs;

pub(crate) fn run(global: &GlobalArgs) -> anyhow::Result<()> {
    let _ = global.data_dir();
    anyhow::bail!("the workstation is not built yet (issue 8)")
}
