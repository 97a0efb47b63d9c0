//! Headless teleop: scripted gamepad input (twists, gripper, mark buttons) → a demonstration whose
//! first label revision is the operator's marks. Asserts on the episode file and the store.

use sadp_core::FrameSource;
use sadp_e2e::{Workspace, assert_ok};
use sadp_sessions::{EpisodeReader, Store};

const SCRIPT: &str = r#"
set_task "put the rubbish in the bin"
plan
plan_accept
teleop_start
twist 0.0 0.0 -0.05 0 0 0
teleop_step 6
gripper_toggle
mark_subgoal_end
twist 0 0 0.05 0 0 0
teleop_step 5
mark_subgoal_end
twist 0.05 0.05 0 0 0 0
teleop_step 8
mark_subgoal_end
jog z-
gripper_toggle
snapshot teleop
teleop_finish
open_episode latest
snapshot opened
quit
"#;

#[test]
fn teleop_demonstration_with_marked_boundaries() {
    let ws = Workspace::new();
    let out = ws.run_script("teleop", SCRIPT, &[]);
    assert_ok(&out);

    let files = ws.episode_files();
    let demo = files
        .iter()
        .find(|f| f.to_string_lossy().contains("teleop"))
        .unwrap_or_else(|| panic!("a teleop episode among {files:?}"));
    let reader = EpisodeReader::open(demo).expect("demonstration readable");
    // 6 + 1 (gripper) + 5 + 8 + 1 (jog) + 1 (gripper) steps.
    assert_eq!(reader.n_frames(), 22);
    let steps = reader.read_steps().expect("steps");
    assert!(steps.iter().all(|s| s.frame.source == FrameSource::Teleop));
    // The twist moved the commanded TCP down, then up.
    let z0 = steps[0].frame.action[2];
    let z5 = steps[5].frame.action[2];
    assert!(z5 < z0, "descending: {z0} → {z5}");
    // The gripper command closed at frame 6 and opened again on the last frame.
    assert_eq!(steps[5].frame.action[7], 1.0);
    assert_eq!(steps[6].frame.action[7], 0.0);
    assert_eq!(steps[21].frame.action[7], 1.0);
    // Subgoal index follows the marks: frames 0..=6 subgoal 0, 7..=11 subgoal 1, 12..=19 subgoal 2.
    let idx: Vec<u32> = steps.iter().map(|s| s.frame.subgoal_index).collect();
    assert_eq!(&idx[..7], &[0; 7]);
    assert_eq!(&idx[7..12], &[1; 5]);
    assert_eq!(&idx[12..20], &[2; 8]);
    assert_eq!(&idx[20..], &[3; 2]);

    let store = Store::open(&ws.data()).expect("store");
    let rec = store
        .episode_by_path(demo)
        .expect("query")
        .expect("the demonstration is registered");
    let revs = store.label_revisions(rec.id).expect("revisions");
    assert_eq!(revs.len(), 1, "one revision: the operator's marks");
    assert_eq!(revs[0].author, "operator");
    let ends: Vec<(u32, u32)> = revs[0]
        .labels
        .segments()
        .iter()
        .map(|s| (s.first, s.last))
        .collect();
    assert_eq!(ends, vec![(0, 6), (7, 11), (12, 19), (20, 21)]);
    assert_eq!(
        revs[0]
            .labels
            .continuation()
            .iter()
            .filter(|&&y| y == 0)
            .count(),
        4
    );

    // The store's label revision is the marks: the annotation screen shows segment ends 6, 11, 19.
    let opened = ws.snapshot("opened");
    assert!(opened.contains("frames 22"), "{opened}");
    for (first, last) in [(0, 6), (7, 11), (12, 19), (20, 21)] {
        let row = opened.lines().find(|l| {
            let cols: Vec<&str> = l.split_whitespace().collect();
            cols.windows(2)
                .any(|w| w == [first.to_string(), last.to_string()])
        });
        assert!(row.is_some(), "segment {first}..={last} in\n{opened}");
    }
}
