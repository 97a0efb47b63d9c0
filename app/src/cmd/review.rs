//! `sadp-tui review`: bulk review and queueing from the command line — e.g. accept the
//! generator's successful demonstrations and queue them for export, without opening the TUI.
//! Per-episode review with boundary fixes happens in the TUI's annotation pane.

use anyhow::Context;
use sadp_sessions::{ReviewState, Store};

use crate::config::GlobalArgs;

/// Options of `sadp-tui review`.
#[derive(Debug, clap::Args)]
pub(crate) struct ReviewArgs {
    /// Accept every unreviewed episode that has a label revision.
    #[arg(long)]
    accept_unreviewed: bool,
    /// Queue every accepted episode that is not queued yet.
    #[arg(long)]
    queue: bool,
    /// Only episodes of this scene / task (e.g. put_rubbish_in_bin).
    #[arg(long)]
    task: Option<String>,
    /// Author recorded with each review.
    #[arg(long, default_value = "cli")]
    author: String,
}

pub(crate) fn run(global: &GlobalArgs, args: ReviewArgs) -> anyhow::Result<()> {
    let dir = global.data_dir();
    let _lock = super::lock_data_folder(global, "review")?;
    let store =
        Store::open(&dir).with_context(|| format!("opening the store in {}", dir.display()))?;
    let task = match &args.task {
        Some(t) => Some(t.parse::<sadp_core::TaskId>()?.name().to_owned()),
        None => None,
    };
    let queued: std::collections::HashSet<_> = store
        .queue_entries(None)?
        .into_iter()
        .map(|e| e.episode)
        .collect();
    let (mut accepted, mut queued_now, mut skipped) = (0, 0, 0);
    for ep in store.episodes()? {
        if task.as_deref().is_some_and(|t| t != ep.meta.scene) {
            continue;
        }
        let mut review = ep.review;
        if args.accept_unreviewed && review == ReviewState::Unreviewed {
            if store.latest_labels(ep.id)?.is_none() {
                skipped += 1;
                continue;
            }
            store.set_review(
                ep.id,
                ReviewState::Accepted,
                &args.author,
                "bulk accept (sadp-tui review)",
            )?;
            review = ReviewState::Accepted;
            accepted += 1;
        }
        if args.queue && review == ReviewState::Accepted && !queued.contains(&ep.id) {
            store.queue_episode(ep.id)?;
            queued_now += 1;
        }
    }
    println!(
        "review: {accepted} accepted, {queued_now} queued, {skipped} skipped (no labels) in {}",
        dir.display()
    );
    Ok(())
}
