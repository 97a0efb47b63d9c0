//! `sadp-tui metrics`. Not built yet (issue 9).

use crate::config::GlobalArgs;

/// Options of `sadp-tui metrics`.
#[derive(Debug, clap::Args)]
pub(crate) struct MetricsArgs {}

pub(crate) fn run(_global: &GlobalArgs, _args: MetricsArgs) -> anyhow::Result<()> {
    anyhow::bail!("`sadp-tui metrics` is not built yet (issue 9)")
}
