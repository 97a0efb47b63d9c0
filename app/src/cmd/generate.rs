//! `sadp-tui generate`. Not built yet (issue 4).

use crate::config::GlobalArgs;

/// Options of `sadp-tui generate`.
#[derive(Debug, clap::Args)]
pub(crate) struct GenerateArgs {}

pub(crate) fn run(_global: &GlobalArgs, _args: GenerateArgs) -> anyhow::Result<()> {
    anyhow::bail!("`sadp-tui generate` is not built yet (issue 4)")
}
