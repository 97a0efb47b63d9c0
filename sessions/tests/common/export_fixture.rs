//! A store with two accepted, relabelled, queued episodes (shared by the export test, the
//! Python check's fixture example and the benchmark).
#![allow(dead_code, unreachable_pub, clippy::unwrap_used)]

use std::path::Path;

use sadp_core::{LabelSet, Segment};
use sadp_sessions::{EpisodeId, ReviewState, Store};

use super::write_episode;

/// Segments of four subgoals over `n` frames, boundaries shifted by `shift`.
pub fn four_segments(n: u32, shift: u32) -> LabelSet {
    let q = n / 4;
    let texts = [
        "grasp the rubbish",
        "lift the rubbish to a safe height",
        "move the rubbish above the bin",
        "release the rubbish into the bin",
    ];
    let ends = [q - 1 + shift, 2 * q - 1, 3 * q - 1 - shift, n - 1];
    let mut first = 0;
    let segments = texts
        .iter()
        .zip(ends)
        .map(|(t, last)| {
            let s = Segment::new(*t, first, last);
            first = last + 1;
            s
        })
        .collect();
    LabelSet::new(n, segments).unwrap()
}

/// Records `n_episodes` episodes of `frames` frames with `points` points into the store's
/// episode folder, gives each two label revisions (scripted, then an operator edit), accepts and
/// queues them. Returns the episode ids.
pub fn queued_store(store: &Store, n_episodes: u32, frames: u32, points: usize) -> Vec<EpisodeId> {
    let mut ids = Vec::new();
    for e in 0..n_episodes {
        let path = store.episodes_dir().join(format!("ep{e:03}.mcap"));
        write_episode(&path, 100 + u64::from(e), frames, points);
        let ep = store.register_episode(&path).unwrap();
        store
            .add_label_revision(
                ep.id,
                &four_segments(frames, 0),
                "generate",
                "scripted labels",
            )
            .unwrap();
        store
            .add_label_revision(
                ep.id,
                &four_segments(frames, 1 + e % 2),
                "alice",
                "boundaries fixed",
            )
            .unwrap();
        store
            .set_review(ep.id, ReviewState::Accepted, "alice", "good")
            .unwrap();
        store.queue_episode(ep.id).unwrap();
        ids.push(ep.id);
    }
    ids
}

/// Opens (creating) a store under `dir/data`.
pub fn store_in(dir: &Path) -> Store {
    Store::open(&dir.join("data")).unwrap()
}
