//! The retraining queue's transitions driven by the store's run-level methods (start, finish or
//! fail a training run; deploy a bundle), on a real SQLite store in a temporary folder.
#![allow(clippy::unwrap_used)]

mod common;

use sadp_core::{LabelSet, Segment};
use sadp_sessions::{QueueEntry, QueueEntryId, QueueState, ReviewState, Store, StoreError};

/// A store with `n` accepted, labelled episodes, each queued once.
fn queued(n: u64) -> (tempfile::TempDir, Store, Vec<QueueEntry>) {
    let dir = tempfile::tempdir().unwrap();
    let store = Store::open(dir.path()).unwrap();
    let mut entries = Vec::new();
    for i in 0..n {
        let path = store.episodes_dir().join(format!("ep{i}.mcap"));
        common::write_episode(&path, i, 20, 16);
        let ep = store.register_episode(&path).unwrap();
        store
            .set_review(ep.id, ReviewState::Accepted, "alice", "ok")
            .unwrap();
        let labels = LabelSet::new(
            20,
            vec![
                Segment::new("grasp the rubbish", 0, 9),
                Segment::new("lift the rubbish to a safe height", 10, 19),
            ],
        )
        .unwrap();
        store
            .add_label_revision(ep.id, &labels, "alice", "first")
            .unwrap();
        entries.push(store.queue_episode(ep.id).unwrap());
    }
    (dir, store, entries)
}

fn ids(entries: &[QueueEntry]) -> Vec<QueueEntryId> {
    entries.iter().map(|e| e.id).collect()
}

fn states(store: &Store, ids: &[QueueEntryId]) -> Vec<QueueState> {
    ids.iter()
        .map(|&id| store.queue_entry(id).unwrap().state)
        .collect()
}

fn bundle(dir: &tempfile::TempDir, store: &Store, id: &str) {
    let path = dir.path().join(id);
    std::fs::create_dir_all(&path).unwrap();
    std::fs::write(path.join("policy.json"), id.as_bytes()).unwrap();
    store
        .register_bundle(id, &path, &serde_json::json!({}))
        .unwrap();
}

#[test]
fn a_run_moves_exported_entries_to_training_then_trained_then_deployed() {
    let (dir, store, entries) = queued(2);
    let ids = ids(&entries);
    for &id in &ids {
        store.advance_queue_entry(id, QueueState::Exported).unwrap();
    }
    assert_eq!(store.start_training(&ids, false).unwrap(), ids);
    assert_eq!(states(&store, &ids), vec![QueueState::Training; 2]);
    bundle(&dir, &store, "b1");
    store.finish_training(&ids, "b1").unwrap();
    assert_eq!(states(&store, &ids), vec![QueueState::Trained; 2]);
    assert_eq!(
        store.queue_entry(ids[0]).unwrap().bundle.as_deref(),
        Some("b1")
    );
    // Deploying another bundle leaves these entries trained.
    bundle(&dir, &store, "b2");
    store.deploy_bundle("b2").unwrap();
    assert_eq!(states(&store, &ids), vec![QueueState::Trained; 2]);
    // Deploying theirs moves them, in the same transaction as the deployed flag.
    let b = store.deploy_bundle("b1").unwrap();
    assert!(b.deployed);
    assert_eq!(states(&store, &ids), vec![QueueState::Deployed; 2]);
    assert!(!store.bundle("b2").unwrap().deployed);
}

#[test]
fn only_exported_entries_start_training_and_a_refusal_changes_nothing() {
    let (_dir, store, entries) = queued(3);
    let ids = ids(&entries);
    store
        .advance_queue_entry(ids[0], QueueState::Exported)
        .unwrap();
    store
        .advance_queue_entry(ids[1], QueueState::Exported)
        .unwrap();
    // ids[2] is still queued: the whole run is refused.
    let err = store.start_training(&ids, true).unwrap_err();
    assert!(matches!(err, StoreError::NotTrainable { entry, .. } if entry == ids[2].0));
    assert!(
        err.to_string()
            .contains(&format!("queue entry {} is queued", ids[2])),
        "{err}"
    );
    assert_eq!(
        states(&store, &ids),
        vec![
            QueueState::Exported,
            QueueState::Exported,
            QueueState::Queued
        ]
    );
    // One entry already training (an interrupted run): refused unless resuming.
    let two = &ids[..2];
    store
        .advance_queue_entry(ids[0], QueueState::Training)
        .unwrap();
    let err = store.start_training(two, false).unwrap_err();
    let msg = err.to_string();
    assert!(
        msg.contains(&format!("queue entry {} is training", ids[0])) && msg.contains("resume"),
        "{msg}"
    );
    assert_eq!(states(&store, two)[1], QueueState::Exported);
    assert_eq!(store.start_training(two, true).unwrap(), vec![ids[1]]);
    assert_eq!(states(&store, two), vec![QueueState::Training; 2]);
}

#[test]
fn a_failed_run_fails_every_entry_with_the_reason() {
    let (_dir, store, entries) = queued(2);
    let ids = ids(&entries);
    for &id in &ids {
        store.advance_queue_entry(id, QueueState::Exported).unwrap();
    }
    store.start_training(&ids, false).unwrap();
    assert!(store.fail_training(&ids, "  ").is_err());
    assert_eq!(states(&store, &ids), vec![QueueState::Training; 2]);
    store.fail_training(&ids, "training failed: oom").unwrap();
    for &id in &ids {
        let e = store.queue_entry(id).unwrap();
        assert_eq!(e.state, QueueState::Failed);
        assert_eq!(e.reason.as_deref(), Some("training failed: oom"));
    }
    // Failed is final: a second failure is refused for all.
    assert!(matches!(
        store.fail_training(&ids, "again"),
        Err(StoreError::IllegalTransition { .. })
    ));
    // A bundle that is not registered cannot finish a run.
    assert!(store.finish_training(&ids, "nope").is_err());
}
