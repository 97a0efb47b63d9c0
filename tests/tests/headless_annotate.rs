//! Headless annotation: open → fix a boundary → save → accept → queue. Asserts that the store
//! holds a new label revision (the old one kept), the review state and the queue entry.

use sadp_e2e::{Workspace, assert_ok};
use sadp_sessions::{QueueState, ReviewState, Store};

const RECORD: &str = r#"
set_task "open the drawer"
plan
plan_accept
step 10
force_switch
step 12
save_episode
quit
"#;

const FIX: &str = r#"
open_episode latest
snapshot before
boundary_move 1 -3
snapshot moved
labels_save
episode_accept
queue_episode
open_episode latest
snapshot reopened
screen queue
snapshot queue
quit
"#;

#[test]
fn open_fix_boundary_accept_queue() {
    let ws = Workspace::new();
    assert_ok(&ws.run_script("record", RECORD, &[]));
    assert_ok(&ws.run_script("fix", FIX, &[]));
    let before = ws.snapshot("before");
    // force_switch after 10 frames: the next frame (10) ends the first segment.
    assert!(
        before.lines().any(|l| l
            .split_whitespace()
            .collect::<Vec<_>>()
            .windows(2)
            .any(|w| w == ["0", "10"])),
        "{before}"
    );
    let moved = ws.snapshot("moved");
    assert!(moved.contains("edited"), "{moved}");
    let reopened = ws.snapshot("reopened");
    // The saved revision has the boundary three frames earlier.
    assert!(
        reopened.lines().any(|l| l
            .split_whitespace()
            .collect::<Vec<_>>()
            .windows(2)
            .any(|w| w == ["0", "7"])),
        "{reopened}"
    );
    assert!(reopened.contains("accepted"), "{reopened}");
    let store = Store::open(&ws.data()).expect("store");
    let eps = store.episodes().expect("episodes");
    assert_eq!(eps.len(), 1);
    assert_eq!(eps[0].review, ReviewState::Accepted);
    let revs = store.label_revisions(eps[0].id).expect("revisions");
    assert_eq!(
        revs.len(),
        2,
        "the first revision is kept, the fix is a new one"
    );
    assert_eq!(revs[0].labels.segments()[0].last, 10);
    assert_eq!(revs[1].labels.segments()[0].last, 7);
    assert!(!revs[1].reason.is_empty(), "the revision says why");
    let queue: Vec<_> = store.queue_entries(None).expect("queue");
    assert_eq!(queue.len(), 1);
    assert_eq!(queue[0].episode, eps[0].id);
    assert_eq!(queue[0].state, QueueState::Queued);

    let queue = ws.snapshot("queue");
    assert!(queue.contains("open_drawer"), "{queue}");
    assert!(queue.contains("queued"), "{queue}");
}
