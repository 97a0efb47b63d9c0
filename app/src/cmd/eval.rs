//! `sadp-tui eval`. Not built yet (issue 9).

use crate::config::GlobalArgs;

/// Options of `sadp-tui eval`.
#[derive(Debug, clap::Args)]
pub(crate) struct EvalArgs {}

pub(crate) fn run(_global: &GlobalArgs, _args: EvalArgs) -> anyhow::Result<()> {
    anyhow::bail!("`sadp-tui eval` is not built yet (issue 9)")
}
