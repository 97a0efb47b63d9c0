//! Judged success: a simulator episode records the simulator's verdict on the task (in the
//! episode file's metadata and so in the store), and the rollout screen shows it when the run
//! ends. A teleop demonstration that puts the rubbish in the bin is judged a success; a rollout
//! that never touches it is judged a failure; `save_episode_failed` overrides the judge.
//!
//! Needs the simulator (`SADP_E2E_ROBOT` unset or `sim`): only it judges.

use sadp_core::TaskId;
use sadp_e2e::{Workspace, assert_ok};
use sadp_robot::{Robot, SceneSpec};
use sadp_sessions::{EpisodeReader, Store};
use sadp_sim::{SimConfig, SimRobot};

/// Control period of a headless step (s).
const DT: f64 = 0.1;

/// Script lines that move the commanded TCP from `from` to `to` in a straight line at about
/// `speed` m/s, with the gripper as it is.
fn move_lines(from: [f64; 3], to: [f64; 3], speed: f64) -> String {
    let d = [to[0] - from[0], to[1] - from[1], to[2] - from[2]];
    let dist = d.iter().map(|v| v * v).sum::<f64>().sqrt();
    let n = (dist / (speed * DT)).ceil().max(1.0);
    let v = d.map(|x| x / (n * DT));
    format!(
        "twist {:.6} {:.6} {:.6} 0 0 0\nteleop_step {}\n",
        v[0], v[1], v[2], n as u32
    )
}

/// A teleop demonstration that picks the rubbish of `put_rubbish_in_bin` seed 0 and drops it
/// into the bin, from the scene's layout as the simulator builds it.
fn put_rubbish_in_bin_by_teleop() -> String {
    let mut sim = SimRobot::new(SimConfig::default());
    sim.reset(SceneSpec {
        task: TaskId::PutRubbishInBin,
        seed: 0,
    })
    .expect("scene");
    let home = sim.tcp_pose().position;
    let rubbish = sim.object_pose("rubbish").expect("rubbish").position;
    let bin = sim.drop_point("bin").expect("bin");
    let above = |p: [f64; 3], z: f64| [p[0], p[1], z];
    let mut s =
        String::from("set_task \"put the rubbish in the bin\"\nplan\nplan_accept\nteleop_start\n");
    s += &move_lines(home, above(rubbish, home[2]), 0.2);
    s += &move_lines(above(rubbish, home[2]), rubbish, 0.1);
    // Close (one step), and hold still while the fingers close on it.
    s += "twist 0 0 0 0 0 0\ngripper_toggle\nteleop_step 4\n";
    s += &move_lines(rubbish, above(rubbish, 0.25), 0.1);
    s += &move_lines(above(rubbish, 0.25), above(bin, 0.25), 0.2);
    // Open over the bin and let it fall and settle.
    s += "twist 0 0 0 0 0 0\ngripper_toggle\nteleop_step 10\nteleop_finish\nquit\n";
    s
}

fn store_successes(ws: &Workspace) -> Vec<Option<bool>> {
    let store = Store::open(&ws.data()).expect("store");
    let eps = store.episodes().expect("episodes");
    eps.iter().map(|e| e.meta.success).collect()
}

#[test]
fn a_demonstration_that_puts_the_rubbish_in_the_bin_is_judged_a_success() {
    let ws = Workspace::new();
    let out = ws.run_script("success", &put_rubbish_in_bin_by_teleop(), &[]);
    assert_ok(&out);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("episode recorded as a success"),
        "the status line says it: {stderr}"
    );
    // plan_accept opened a rollout episode that teleop_start closed unsaved: the demonstration
    // is the teleop file.
    let files = ws.episode_files();
    let demo = files
        .iter()
        .find(|f| f.to_string_lossy().ends_with("-teleop.mcap"))
        .unwrap_or_else(|| panic!("a teleop episode among {files:?}"));
    let reader = EpisodeReader::open(demo).expect("episode");
    assert_eq!(reader.meta().success, Some(true), "the file's metadata");
    assert_eq!(store_successes(&ws), [Some(true)], "the store's record");
}

#[test]
fn a_rollout_that_leaves_the_rubbish_is_judged_a_failure_and_the_screen_says_so() {
    let ws = Workspace::new();
    let script = "set_task \"put the rubbish in the bin\"\nplan\nplan_accept\n\
        step 3\nforce_switch\nstep 1\nforce_switch\nstep 1\nforce_switch\nstep 1\n\
        force_switch\nstep 1\nsnapshot done\nsave_episode\nquit\n";
    let out = ws.run_script("failure", script, &[]);
    assert_ok(&out);
    let done = ws.snapshot("done");
    assert!(
        done.contains("all 4 done · judged: task NOT achieved"),
        "the rollout screen shows the verdict: {done}"
    );
    let files = ws.episode_files();
    assert_eq!(files.len(), 1, "{files:?}");
    let reader = EpisodeReader::open(&files[0]).expect("episode");
    assert_eq!(reader.meta().success, Some(false));
    assert_eq!(store_successes(&ws), [Some(false)]);
}

#[test]
fn save_episode_failed_overrides_a_successful_verdict() {
    let ws = Workspace::new();
    let script = put_rubbish_in_bin_by_teleop().replace("teleop_finish\n", "save_episode_failed\n");
    let out = ws.run_script("override", &script, &[]);
    assert_ok(&out);
    assert_eq!(
        store_successes(&ws),
        [Some(false)],
        "the operator's word wins"
    );
}

#[test]
fn the_operator_overrides_the_judged_verdict_in_review_and_the_file_keeps_the_judge_s() {
    let ws = Workspace::new();
    let script = "set_task \"put the rubbish in the bin\"\nplan\nplan_accept\n\
        step 3\nforce_switch\nstep 1\nforce_switch\nstep 1\nforce_switch\nstep 1\n\
        force_switch\nstep 1\nsave_episode\nscreen episodes\nrefresh_episodes\n\
        open_episode latest\nepisode_success true\nquit\n";
    let out = ws.run_script("review-override", script, &[]);
    assert_ok(&out);
    assert_eq!(
        store_successes(&ws),
        [Some(true)],
        "the store holds the operator's verdict"
    );
    let files = ws.episode_files();
    let reader = EpisodeReader::open(&files[0]).expect("episode");
    assert_eq!(
        reader.meta().success,
        Some(false),
        "the file keeps the judge's verdict"
    );
    let store = Store::open(&ws.data()).expect("store");
    let id = store.episodes().expect("episodes")[0].id;
    let notes: Vec<String> = store
        .review_history(id)
        .expect("history")
        .into_iter()
        .map(|e| e.note)
        .collect();
    assert!(
        notes
            .iter()
            .any(|n| n == "success set to success (recorded: failure)"),
        "{notes:?}"
    );
}
