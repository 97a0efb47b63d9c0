//! `sadp-tui train`. Not built yet (issue 6).

use crate::config::GlobalArgs;

/// Options of `sadp-tui train`.
#[derive(Debug, clap::Args)]
pub(crate) struct TrainArgs {}

pub(crate) fn run(_global: &GlobalArgs, _args: TrainArgs) -> anyhow::Result<()> {
    anyhow::bail!("`sadp-tui train` is not built yet (issue 6)")
}
