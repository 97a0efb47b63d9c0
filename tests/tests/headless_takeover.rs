//! Takeover, headless: the shipped policy runs, the operator takes over from where the arm is (no
//! reset, the same episode), jogs it, marks the active subgoal's end and hands back; the policy
//! resumes at the next subgoal. Asserts on the episode file: each frame's source, the takeover's
//! events, the subgoal the mark ended; and that a policy step is refused while taken over.

use sadp_core::FrameSource;
use sadp_e2e::{Workspace, assert_ok};
use sadp_sessions::{EpisodeReader, Store};

const SCRIPT: &str = r#"
set_task "put the rubbish in the bin"
plan
plan_accept
step 5
take_over
step 1
twist 0.0 0.0 -0.05 0 0 0
teleop_step 4
mark_subgoal_end
snapshot taken-over
hand_back
step 3
snapshot handed-back
save_episode
open_episode latest
snapshot opened
quit
"#;

#[test]
fn takeover_and_hand_back_record_each_frames_source_in_one_episode() {
    let ws = Workspace::new();
    let out = ws.run_script(
        "takeover",
        SCRIPT,
        &["--policy", "policies/put_rubbish_in_bin"],
    );
    assert_ok(&out);

    let files = ws.episode_files();
    assert_eq!(files.len(), 1, "one episode, never reset: {files:?}");
    let contents = EpisodeReader::open(&files[0])
        .expect("episode readable")
        .read()
        .expect("decodes");
    let sources: Vec<FrameSource> = contents.steps.iter().map(|s| s.frame.source).collect();
    // 5 policy steps, the refused `step 1` records nothing, 4 operator steps, 3 policy steps.
    let mut expected = vec![FrameSource::Policy; 5];
    expected.extend([FrameSource::Teleop; 4]);
    expected.extend([FrameSource::Policy; 3]);
    assert_eq!(sources, expected);
    // The operator's frames carry no score; the policy's do, before and after.
    assert!(contents.steps[..5].iter().all(|s| s.frame.p_t.is_some()));
    assert!(contents.steps[5..9].iter().all(|s| s.frame.p_t.is_none()));
    assert!(contents.steps[9..].iter().all(|s| s.frame.p_t.is_some()));
    // The jog moved the commanded TCP down from where the policy left it (no reset).
    let z = |k: usize| contents.steps[k].frame.action[2];
    assert!(
        z(8) < z(5),
        "descending while taken over: {} → {}",
        z(5),
        z(8)
    );
    assert!(
        (contents.steps[5].frame.proprio[14] - contents.steps[4].frame.proprio[14]).abs() < 0.05,
        "the takeover starts where the policy's last step left the arm"
    );
    // The mark ended the active subgoal on the last operator frame: the policy resumes on the next.
    let before = contents.steps[8].frame.subgoal_index;
    assert_eq!(contents.steps[9].frame.subgoal_index, before + 1);
    let events: Vec<&str> = contents.events.iter().map(|e| e.text.as_str()).collect();
    assert!(
        events
            .iter()
            .any(|e| e.contains("operator takes over after step 5")),
        "{events:?}"
    );
    assert!(
        events
            .iter()
            .any(|e| e.contains("operator hands back to the policy after step 9")),
        "{events:?}"
    );

    let taken = ws.snapshot("taken-over");
    assert!(taken.contains("TAKEOVER"), "{taken}");
    let log = String::from_utf8_lossy(&out.stderr);
    let refused = format!("{}{}", log, String::from_utf8_lossy(&out.stdout));
    assert!(
        refused.contains("the operator has the arm"),
        "the policy step while taken over is refused, said: {refused}"
    );

    let store = Store::open(&ws.data()).expect("store");
    let rec = store
        .episode_by_path(&files[0])
        .expect("query")
        .expect("registered");
    let revs = store.label_revisions(rec.id).expect("revisions");
    assert_eq!(revs.len(), 1);
    assert!(revs[0].reason.contains("taken over"), "{}", revs[0].reason);
    // The annotate timeline marks the operator's frames.
    let opened = ws.snapshot("opened");
    assert!(opened.contains("frames 12"), "{opened}");
}
