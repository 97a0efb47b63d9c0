//! Headless: task → plan → edit → accept → 30 steps → save. Asserts on the episode file (frames,
//! metadata with the edited plan) and on the store's record of it, not only on the exit code.

use sadp_core::FrameSource;
use sadp_e2e::{Workspace, assert_ok};
use sadp_sessions::{EpisodeReader, ReviewState, Store};

const SCRIPT: &str = r#"
# task → plan → edit → accept → 30 steps → save
set_task "put the rubbish in the bin"
plan
snapshot planned
plan_reword 2 "lift the rubbish high"
plan_insert 3 "check the grasp"
plan_delete 3
plan_move 4 -1
plan_accept
step 30
snapshot after-steps
save_episode
screen episodes
snapshot episodes
quit
"#;

#[test]
fn plan_edit_accept_step_save() {
    let ws = Workspace::new();
    let out = ws.run_script("rollout", SCRIPT, &[]);
    assert_ok(&out);

    let planned = ws.snapshot("planned");
    assert!(planned.contains("grasp the rubbish"), "{planned}");
    assert!(planned.contains("Plan (review"), "{planned}");

    let files = ws.episode_files();
    assert_eq!(files.len(), 1, "one episode file: {files:?}");
    let reader = EpisodeReader::open(&files[0]).expect("episode readable");
    assert!(!reader.is_interrupted(), "the episode was closed");
    assert_eq!(reader.n_frames(), 30);
    let meta = reader.meta();
    assert_eq!(meta.instruction, "put the rubbish in the bin");
    assert_eq!(meta.scene, "put_rubbish_in_bin");
    let texts = meta.plan.texts();
    assert_eq!(
        texts[1], "lift the rubbish high",
        "the edit reached the file: {texts:?}"
    );
    assert_eq!(texts.len(), 4);
    // plan_move 4 -1 swapped the last two subgoals.
    assert_eq!(texts[2], "release the rubbish into the bin", "{texts:?}");
    let steps = reader.read_steps().expect("steps decode");
    assert_eq!(steps.len(), 30);
    for (i, s) in steps.iter().enumerate() {
        assert_eq!(s.frame.step, i as u32);
        assert_eq!(s.frame.proprio.len(), 20);
    }
    // Without a policy bundle the steps are scripted (the robot holds its pose) — said, not faked.
    assert!(
        steps
            .iter()
            .all(|s| s.frame.source == FrameSource::Script && s.frame.p_t.is_none())
    );

    // The store registered the file with a first label revision covering the 30 frames.
    let store = Store::open(&ws.data()).expect("store");
    let eps = store.episodes().expect("episodes");
    assert_eq!(eps.len(), 1);
    assert_eq!(eps[0].n_frames, 30);
    assert_eq!(eps[0].review, ReviewState::Unreviewed);
    assert_eq!(eps[0].path, files[0].canonicalize().expect("path"));
    let revs = store.label_revisions(eps[0].id).expect("revisions");
    assert_eq!(revs.len(), 1);
    assert_eq!(revs[0].labels.n_frames(), 30);
    assert_eq!(revs[0].labels.segments()[0].text, "grasp the rubbish");

    let after = ws.snapshot("after-steps");
    assert!(after.contains("step 30/"), "{after}");
    assert!(after.contains("NOT LOADED"), "{after}");
    let episodes = ws.snapshot("episodes");
    assert!(episodes.contains("put_rubbish_in_bin"), "{episodes}");
    assert!(episodes.contains("unreviewed"), "{episodes}");
    assert!(
        episodes.contains(" 30 "),
        "the list shows 30 frames: {episodes}"
    );
}
