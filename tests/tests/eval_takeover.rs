//! `sadp-tui eval --take-over scripted` (issue 32): on a training-side scene, a stalled rollout is
//! taken over by the scripted operator, which finishes the task from where the policy left it;
//! the episode's frames after the takeover are the operator's (source teleop), its labels cover
//! every frame, its review is accepted, and the export counts it as a correction. Evaluation
//! scenes are refused in one line, and the option needs --record.

use std::process::Output;

use sadp_core::FrameSource;
use sadp_e2e::{Workspace, assert_ok, workspace_root};
use sadp_sessions::{EpisodeReader, ReviewState, Store};

fn tui(ws: &Workspace, args: &[&str]) -> Output {
    ws.tui().args(args).output().expect("sadp-tui runs")
}

/// `eval` of the shipped PutRubbishInBin bundle on one episode of eval seed `seeds`, then `rest`.
fn eval(ws: &Workspace, seeds: &str, rest: &[&str]) -> Output {
    let policy = workspace_root()
        .join("policies/put_rubbish_in_bin")
        .display()
        .to_string();
    let head = [
        "eval",
        "--task",
        "put_rubbish_in_bin",
        "--policy",
        &policy,
        "--episodes",
        "1",
        "--seeds",
        seeds,
    ];
    tui(ws, &[&head[..], rest].concat())
}

#[test]
fn a_stalled_rollout_on_a_training_scene_is_finished_by_the_scripted_operator() {
    let ws = Workspace::new();
    let json = ws.dir.path().join("eval.json");
    let json_s = json.display().to_string();
    // Three steps on one subgoal count as a stall here, so the operator takes over at once.
    let out = eval(
        &ws,
        "0",
        &[
            "--record",
            "--take-over",
            "scripted",
            "--take-over-after",
            "3",
            "--json",
            &json_s,
        ],
    );
    assert_ok(&out);
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).expect("json")).expect("json");
    let ep = &v["tasks"][0]["episodes"][0];
    assert_eq!(ep["takeover"], 3, "taken over after the third step: {ep}");
    assert_eq!(
        ep["success"], true,
        "the scripted operator finished the task: {ep}"
    );
    let store = Store::open(&ws.data()).expect("store");
    let records = store.episodes().expect("episodes");
    assert_eq!(records.len(), 1);
    let rec = &records[0];
    assert_eq!(
        rec.review,
        ReviewState::Accepted,
        "a successful correction is accepted"
    );
    let steps = EpisodeReader::open(&rec.path)
        .expect("mcap")
        .read_steps()
        .expect("steps");
    let sources: Vec<FrameSource> = steps.iter().map(|s| s.frame.source).collect();
    assert!(
        sources[..3].iter().all(|&s| s == FrameSource::Policy),
        "{sources:?}"
    );
    assert!(
        sources[3..].iter().all(|&s| s == FrameSource::Teleop),
        "{sources:?}"
    );
    assert!(
        sources.len() > 20,
        "the operator drove the rest of the task"
    );
    // Labels cover every frame, one segment per subgoal, in plan order.
    let labels = store
        .latest_labels(rec.id)
        .expect("labels")
        .expect("a revision");
    assert_eq!(labels.labels.n_frames() as usize, steps.len());
    assert_eq!(labels.labels.segments().len(), 4);
    // Queued and exported, it is a correction.
    store.queue_episode(rec.id).expect("queue");
    let out = tui(
        &ws,
        &[
            "export",
            "--out",
            &ws.dir.path().join("set").display().to_string(),
            "--test-encoder",
            "8",
        ],
    );
    assert_ok(&out);
    let manifest: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(ws.dir.path().join("set/manifest.json")).expect("manifest"),
    )
    .expect("manifest");
    let counts = &manifest["episodes"][0]["frames_by_source"];
    assert_eq!(counts["policy"], 3, "{counts}");
    assert_eq!(
        counts["teleop"].as_u64().map(|n| n as usize),
        Some(steps.len() - 3)
    );
}

#[test]
fn evaluation_scenes_are_never_corrected_and_the_option_needs_record() {
    let ws = Workspace::new();
    let out = eval(&ws, "7", &["--record", "--take-over", "scripted"]);
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("training-side scenes only"), "{stderr}");
    assert_eq!(stderr.trim().lines().count(), 1, "one line: {stderr}");
    let out = eval(&ws, "0", &["--take-over", "scripted"]);
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("--record"), "{stderr}");
}
