//! Pane rows built from what the store worker read: the episode list and the retraining queue.
//! The worker returns store records ([`Listing`]); only the app knows how the panes show them.

use sadp_panes::episodes::EpisodeRow;
use sadp_panes::queue::{BundleRow, QueueRow};

use crate::report::Listing;

/// One row per episode, with the state of its newest queue entry.
pub(crate) fn episode_rows(listing: &Listing) -> Vec<EpisodeRow> {
    listing
        .episodes
        .iter()
        .map(|e| EpisodeRow {
            id: e.id.to_string(),
            task: e.meta.scene.clone(),
            frames: e.n_frames,
            success: e.meta.success,
            review: e.review.as_str().to_owned(),
            queue: listing
                .queue
                .iter()
                .rev()
                .find(|q| q.episode == e.id)
                .map(|q| q.state.as_str().to_owned())
                .unwrap_or_default(),
            source: if e.path.to_string_lossy().contains("-teleop") {
                "teleop".into()
            } else if e.meta.policy.is_some() {
                "policy".into()
            } else {
                "script".into()
            },
        })
        .collect()
}

/// One row per queue entry, oldest first, with its episode's task.
pub(crate) fn queue_rows(listing: &Listing) -> Vec<QueueRow> {
    listing
        .queue
        .iter()
        .map(|q| QueueRow {
            episode: q.episode.to_string(),
            task: listing
                .episodes
                .iter()
                .find(|e| e.id == q.episode)
                .map(|e| e.meta.scene.clone())
                .unwrap_or_default(),
            state: q.state.as_str().to_owned(),
        })
        .collect()
}

/// One row per registered bundle.
pub(crate) fn bundle_rows(listing: &Listing) -> Vec<BundleRow> {
    listing
        .bundles
        .iter()
        .map(|b| {
            // `sadp-train fit` records the corrections it weighted (docs/FORMATS.md).
            let report = &b.provenance["data_report"];
            BundleRow {
                id: b.id.clone(),
                path: b.path.display().to_string(),
                deployed: b.deployed,
                corrected: report["corrections"]["corrected_episodes"].as_u64(),
            }
        })
        .collect()
}
