//! `sadp-tui export`. Not built yet (issue 2).

use crate::config::GlobalArgs;

/// Options of `sadp-tui export`.
#[derive(Debug, clap::Args)]
pub(crate) struct ExportArgs {}

pub(crate) fn run(_global: &GlobalArgs, _args: ExportArgs) -> anyhow::Result<()> {
    anyhow::bail!("`sadp-tui export` is not built yet (issue 2)")
}
