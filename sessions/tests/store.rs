//! The store: refusal of foreign files, label revisions, review, queue state machine, bundles,
//! two connections at once.
#![allow(clippy::unwrap_used)]

mod common;

use sadp_core::{LabelSet, Segment};
use sadp_sessions::{EpisodeStatus, QueueState, ReviewState, Store, StoreError};

fn store_with_episode(frames: u32) -> (tempfile::TempDir, Store, sadp_sessions::EpisodeRecord) {
    let dir = tempfile::tempdir().unwrap();
    let store = Store::open(dir.path()).unwrap();
    let path = store.episodes_dir().join("ep1.mcap");
    common::write_episode(&path, 1, frames, 16);
    let ep = store.register_episode(&path).unwrap();
    (dir, store, ep)
}

fn three_segments(n: u32, a: u32, b: u32) -> LabelSet {
    LabelSet::new(
        n,
        vec![
            Segment::new("grasp the rubbish", 0, a),
            Segment::new("lift the rubbish to a safe height", a + 1, b),
            Segment::new("release the rubbish into the bin", b + 1, n - 1),
        ],
    )
    .unwrap()
}

#[test]
fn opening_a_file_that_is_not_sqlite_fails_and_leaves_it_untouched() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("store.sqlite");
    let content = b"not a database at all, just some notes\n".repeat(100);
    std::fs::write(&path, &content).unwrap();
    let err = Store::open_file(&path).unwrap_err();
    let msg = err.to_string();
    assert!(matches!(err, StoreError::NotSqlite { .. }), "{msg}");
    assert!(
        msg.contains("store.sqlite") && msg.contains("not an SQLite database"),
        "{msg}"
    );
    assert_eq!(std::fs::read(&path).unwrap(), content);
    assert!(!dir.path().join("store.sqlite-wal").exists());
    // The same through the data folder.
    assert!(matches!(
        Store::open(dir.path()),
        Err(StoreError::NotSqlite { .. })
    ));
    assert_eq!(std::fs::read(&path).unwrap(), content);
}

#[test]
fn an_sqlite_database_of_another_program_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("other.sqlite");
    let conn = rusqlite::Connection::open(&path).unwrap();
    conn.execute_batch("CREATE TABLE notes (x TEXT); INSERT INTO notes VALUES ('keep me');")
        .unwrap();
    drop(conn);
    let before = std::fs::read(&path).unwrap();
    let msg = Store::open_file(&path).unwrap_err().to_string();
    assert!(msg.contains("not a sadp store"), "{msg}");
    assert_eq!(std::fs::read(&path).unwrap(), before);
}

#[test]
fn schema_is_versioned_and_reopening_keeps_everything() {
    let (dir, store, ep) = store_with_episode(30);
    assert_eq!(store.schema_version().unwrap(), 2);
    drop(store);
    let store = Store::open(dir.path()).unwrap();
    assert_eq!(store.schema_version().unwrap(), 2);
    let again = store.episode(ep.id).unwrap();
    assert_eq!(again, ep);
    assert_eq!(again.status, EpisodeStatus::Recorded);
    assert_eq!(again.n_frames, 30);
    assert_eq!(again.meta.success, Some(true));
    assert_eq!(again.review, ReviewState::Unreviewed);
    // Registering the same file again is idempotent.
    assert_eq!(store.register_episode(&ep.path).unwrap().id, ep.id);
    assert_eq!(store.episodes().unwrap().len(), 1);
}

#[test]
fn edit_edit_restore_keeps_three_revisions_in_order() {
    let (_dir, store, ep) = store_with_episode(30);
    let first = store
        .add_label_revision(
            ep.id,
            &three_segments(30, 9, 19),
            "generate",
            "scripted labels",
        )
        .unwrap();
    let second = store
        .add_label_revision(
            ep.id,
            &three_segments(30, 11, 19),
            "alice",
            "grasp ends later",
        )
        .unwrap();
    let restored = store
        .restore_label_revision(first.id, "bob", "the first was right")
        .unwrap();
    let all = store.label_revisions(ep.id).unwrap();
    assert_eq!(all.len(), 3);
    assert_eq!(
        all.iter().map(|r| r.revision).collect::<Vec<_>>(),
        vec![1, 2, 3]
    );
    assert_eq!(all[0], first);
    assert_eq!(all[1], second);
    assert_eq!(all[2], restored);
    assert_eq!(restored.labels, first.labels);
    assert_ne!(second.labels, first.labels);
    assert_eq!(restored.restored_from, Some(first.id));
    assert_eq!(
        all.iter().map(|r| r.author.as_str()).collect::<Vec<_>>(),
        vec!["generate", "alice", "bob"]
    );
    assert_eq!(all[1].reason, "grasp ends later");
    assert_eq!(store.latest_labels(ep.id).unwrap().unwrap(), restored);
}

#[test]
fn overlapping_revision_is_refused_and_nothing_changes() {
    let (_dir, store, ep) = store_with_episode(30);
    store
        .add_label_revision(ep.id, &three_segments(30, 9, 19), "generate", "scripted")
        .unwrap();
    let before = store.label_revisions(ep.id).unwrap();
    let err = store
        .add_label_segments(
            ep.id,
            vec![Segment::new("grasp", 0, 12), Segment::new("lift", 10, 29)],
            "alice",
            "overlap",
        )
        .unwrap_err();
    let msg = err.to_string();
    assert!(
        msg.contains("overlaps") && msg.contains("episode 1"),
        "{msg}"
    );
    // A label set for a different frame count is refused too.
    let err = store
        .add_label_revision(ep.id, &three_segments(40, 9, 19), "alice", "wrong length")
        .unwrap_err()
        .to_string();
    assert!(err.contains("40 frames") && err.contains("30"), "{err}");
    assert!(
        store
            .add_label_revision(ep.id, &three_segments(30, 9, 19), " ", "no author")
            .is_err()
    );
    assert_eq!(store.label_revisions(ep.id).unwrap(), before);
}

#[test]
fn queue_follows_its_state_machine() {
    let (dir, store, ep) = store_with_episode(30);
    // Unreviewed and unlabelled episodes are not queued.
    let msg = store.queue_episode(ep.id).unwrap_err().to_string();
    assert!(msg.contains("unreviewed"), "{msg}");
    store
        .set_review(ep.id, ReviewState::Accepted, "alice", "looks good")
        .unwrap();
    let msg = store.queue_episode(ep.id).unwrap_err().to_string();
    assert!(msg.contains("no label revision"), "{msg}");
    store
        .add_label_revision(ep.id, &three_segments(30, 9, 19), "generate", "scripted")
        .unwrap();
    let entry = store.queue_episode(ep.id).unwrap();
    assert_eq!(entry.state, QueueState::Queued);
    let msg = store.queue_episode(ep.id).unwrap_err().to_string();
    assert!(msg.contains("still queued"), "{msg}");

    // Skipping a state is illegal and changes nothing.
    let err = store
        .advance_queue_entry(entry.id, QueueState::Training)
        .unwrap_err();
    assert!(matches!(err, StoreError::IllegalTransition { .. }), "{err}");
    assert!(err.to_string().contains("queued → training"), "{err}");
    assert_eq!(
        store.queue_entry(entry.id).unwrap().state,
        QueueState::Queued
    );

    let bundle_dir = dir.path().join("bundle");
    std::fs::create_dir_all(&bundle_dir).unwrap();
    std::fs::write(bundle_dir.join("policy.json"), b"{}").unwrap();
    let bundle = store
        .register_bundle("sadp-1", &bundle_dir, &serde_json::json!({"epochs": 3}))
        .unwrap();
    assert_eq!(
        bundle.sha256,
        sadp_sessions::sha256_path(&bundle_dir).unwrap()
    );
    assert!(!bundle.deployed);

    for to in [QueueState::Exported, QueueState::Training] {
        assert_eq!(store.advance_queue_entry(entry.id, to).unwrap().state, to);
    }
    store
        .advance_queue_entries(&[entry.id], QueueState::Trained, Some("sadp-1"))
        .unwrap();
    assert_eq!(
        store.queue_entry(entry.id).unwrap().bundle.as_deref(),
        Some("sadp-1")
    );
    store
        .advance_queue_entry(entry.id, QueueState::Deployed)
        .unwrap();
    let err = store.fail_queue_entry(entry.id, "too late").unwrap_err();
    assert!(err.to_string().contains("deployed is final"), "{err}");
    store.deploy_bundle("sadp-1").unwrap();
    assert_eq!(store.deployed_bundle().unwrap().unwrap().id, "sadp-1");

    // A new entry can fail from any active state, with a reason.
    let second = store.queue_episode(ep.id).unwrap();
    assert!(store.fail_queue_entry(second.id, " ").is_err());
    let failed = store
        .fail_queue_entry(second.id, "trainer crashed")
        .unwrap();
    assert_eq!(failed.state, QueueState::Failed);
    assert_eq!(failed.reason.as_deref(), Some("trainer crashed"));
    assert!(
        store
            .advance_queue_entry(second.id, QueueState::Exported)
            .is_err()
    );
    assert_eq!(
        store.queue_entries(Some(QueueState::Failed)).unwrap().len(),
        1
    );
    assert_eq!(store.queue_entries(None).unwrap().len(), 2);

    // Rejecting an episode keeps the review history.
    store
        .set_review(ep.id, ReviewState::Rejected, "bob", "gripper slipped")
        .unwrap();
    let history = store.review_history(ep.id).unwrap();
    assert_eq!(
        history.iter().map(|h| h.state).collect::<Vec<_>>(),
        vec![ReviewState::Accepted, ReviewState::Rejected]
    );
    assert!(
        store
            .queue_episode(ep.id)
            .unwrap_err()
            .to_string()
            .contains("rejected")
    );
}

#[test]
fn a_corrupt_episode_file_is_not_registered() {
    let (_dir, store, _ep) = store_with_episode(10);
    let bad = store.episodes_dir().join("bad.mcap");
    std::fs::write(&bad, b"garbage").unwrap();
    let msg = store.register_episode(&bad).unwrap_err().to_string();
    assert!(
        msg.contains("bad.mcap") && msg.contains("not an MCAP file"),
        "{msg}"
    );
    assert_eq!(store.episodes().unwrap().len(), 1);
    let listed = store.register_unlisted().unwrap();
    assert_eq!(listed.len(), 1);
    assert!(listed[0].1.is_err());
    assert_eq!(store.episodes().unwrap().len(), 1);
}

#[test]
fn two_connections_write_at_once_without_losing_anything() {
    let (dir, store, ep) = store_with_episode(30);
    drop(store);
    let threads: Vec<_> = (0..2)
        .map(|t| {
            let dir = dir.path().to_path_buf();
            std::thread::spawn(move || {
                let store = Store::open(&dir).unwrap();
                for i in 0..25 {
                    let labels = three_segments(30, 5 + (i % 10), 20);
                    store
                        .add_label_revision(ep.id, &labels, &format!("writer {t}"), "concurrent")
                        .unwrap();
                }
            })
        })
        .collect();
    for t in threads {
        t.join().unwrap();
    }
    let store = Store::open(dir.path()).unwrap();
    let revisions = store.label_revisions(ep.id).unwrap();
    assert_eq!(revisions.len(), 50);
    assert_eq!(
        revisions.iter().map(|r| r.revision).collect::<Vec<_>>(),
        (1..=50).collect::<Vec<_>>()
    );
}

#[test]
fn handles_can_move_to_worker_threads() {
    fn send<T: Send>() {}
    fn send_sync<T: Send + Sync>() {}
    send::<Store>();
    send::<sadp_sessions::EpisodeWriter>();
    send_sync::<sadp_sessions::EpisodeReader>();
    send_sync::<StoreError>();
}

#[test]
fn a_store_opened_by_file_path_resolves_relative_episode_paths() {
    let (dir, store, ep) = store_with_episode(10);
    drop(store);
    let store = Store::open_file(&dir.path().join("store.sqlite")).unwrap();
    assert_eq!(store.episode(ep.id).unwrap().path, ep.path);
    assert!(ep.path.is_absolute() && ep.path.exists());
}
