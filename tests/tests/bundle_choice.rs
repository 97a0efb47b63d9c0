//! Which bundle runs, through the real `sadp-tui` (issue 16 item 5; issue 17's bad bundle): the
//! planned task's bundle is loaded and shown, the multi-task fallback is said on screen, a task
//! without a bundle is one line listing the bundles that exist, and a bundle that cannot load
//! (truncated `denoiser.onnx`, wrong action dimension) fails a headless run with its one line
//! instead of running scripted hold steps.

use std::path::{Path, PathBuf};
use std::process::Output;

use sadp_core::FrameSource;
use sadp_e2e::{Workspace, assert_ok, workspace_root};
use sadp_sessions::EpisodeReader;

const ROLLOUT: &str = r#"
set_task "put the rubbish in the bin"
plan
plan_accept
step 3
snapshot rollout
save_episode
quit
"#;

/// A shipped per-task bundle (part of the repository), the copy source of the test's bundles:
/// copied as `policies/default` it stands for the multi-task fallback.
fn shipped() -> Option<PathBuf> {
    let dir = workspace_root().join("policies").join("put_rubbish_in_bin");
    assert!(
        dir.join("policy.json").is_file(),
        "{}: the shipped bundle is missing from the checkout",
        dir.display()
    );
    Some(dir)
}

/// An asset folder (`--assets`): `models/` linked to the workspace's (the text encoder) and an
/// empty `policies/` for the test's bundles.
fn site(ws: &Workspace) -> PathBuf {
    let dir = ws.dir.path().join("site");
    std::fs::create_dir_all(dir.join("policies")).expect("policies/");
    std::os::unix::fs::symlink(workspace_root().join("models"), dir.join("models"))
        .expect("link models/");
    dir
}

fn copy_bundle(src: &Path, dst: &Path) {
    std::fs::create_dir_all(dst).expect("bundle folder");
    for e in std::fs::read_dir(src).expect("bundle").flatten() {
        std::fs::copy(e.path(), dst.join(e.file_name())).expect("copy");
    }
}

/// Rewrites the bundle's `policy.json` with `edit` applied.
fn edit_policy_json(dir: &Path, edit: impl FnOnce(&mut serde_json::Value)) {
    let json = dir.join("policy.json");
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).expect("json")).expect("json");
    edit(&mut v);
    std::fs::write(&json, v.to_string()).expect("json");
}

/// `sadp-tui --store DATA --assets SITE ARGS…` (in SITE), nothing taken from the
/// environment's SADP_*.
fn tui(ws: &Workspace, cwd: &Path, args: &[&str]) -> Output {
    ws.tui()
        .arg("--assets")
        .arg(cwd)
        .args(args)
        .current_dir(cwd)
        .output()
        .expect("run sadp-tui")
}

/// The headless [`ROLLOUT`] on the simulator in `cwd`, with extra arguments.
fn rollout(ws: &Workspace, cwd: &Path, extra: &[&str]) -> Output {
    let script = ws.dir.path().join("rollout.script");
    std::fs::write(&script, ROLLOUT).expect("script");
    let (script, snaps) = (
        script.display().to_string(),
        ws.snapshots().display().to_string(),
    );
    let mut args = vec![
        "--headless",
        "--script",
        &script,
        "--snapshots",
        &snaps,
        "--robot",
        "sim",
    ];
    args.extend(extra);
    tui(ws, cwd, &args)
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// The last stderr line: `main` prints the failure as one line.
fn failure_line(out: &Output) -> String {
    stderr(out).lines().last().unwrap_or_default().to_owned()
}

#[test]
fn the_planned_tasks_bundle_runs_and_the_fallback_is_said() {
    let Some(default) = shipped() else {
        eprintln!("skipped: no shipped policy");
        return;
    };
    // Only the multi-task bundle: it runs, and the operator is told it is the fallback.
    let ws = Workspace::new();
    let cwd = site(&ws);
    copy_bundle(&default, &cwd.join("policies/default"));
    let out = rollout(&ws, &cwd, &[]);
    assert_ok(&out);
    let log = stderr(&out);
    assert!(
        log.contains("warning: no bundle for put_rubbish_in_bin")
            && log.contains("multi-task fallback"),
        "{log}"
    );
    let snap = ws.snapshot("rollout");
    assert!(
        snap.contains("policy: policies/default (multi-task fallback)"),
        "{snap}"
    );
    let files = ws.episode_files();
    let steps = EpisodeReader::open(&files[0])
        .expect("episode")
        .read_steps()
        .expect("steps");
    assert_eq!(steps.len(), 3);
    assert!(steps.iter().all(|s| s.frame.source == FrameSource::Policy));

    // The task's own bundle beats the fallback and is named on screen.
    let ws = Workspace::new();
    let cwd = site(&ws);
    copy_bundle(&default, &cwd.join("policies/default"));
    copy_bundle(&default, &cwd.join("policies/put_rubbish_in_bin"));
    let out = rollout(&ws, &cwd, &[]);
    assert_ok(&out);
    assert!(
        !stderr(&out).contains("multi-task fallback"),
        "{}",
        stderr(&out)
    );
    let snap = ws.snapshot("rollout");
    assert!(
        snap.contains("policy: policies/put_rubbish_in_bin: "),
        "{snap}"
    );
}

#[test]
fn a_task_without_a_bundle_lists_the_bundles_that_exist() {
    let ws = Workspace::new();
    let cwd = site(&ws);
    // A bundle for another task only (the choice reads policy.json's presence, not its content).
    std::fs::create_dir_all(cwd.join("policies/close_drawer")).expect("bundle");
    std::fs::write(cwd.join("policies/close_drawer/policy.json"), b"{}").expect("json");
    let eval = [
        "eval",
        "--episodes",
        "1",
        "--seeds",
        "0",
        "--out",
        "report",
        "--task",
    ];
    let out = tui(&ws, &cwd, &[&eval[..], &["put_rubbish_in_bin"]].concat());
    assert_eq!(out.status.code(), Some(1), "{}", stderr(&out));
    let line = failure_line(&out);
    assert_eq!(stderr(&out).trim().lines().count(), 1, "{}", stderr(&out));
    assert!(
        line.starts_with("sadp-tui: no policy bundle for put_rubbish_in_bin")
            && line.contains("no policies/put_rubbish_in_bin")
            && line.contains("bundles: policies/close_drawer"),
        "{line}"
    );
    // An unknown task names the tasks and the bundles.
    let out = tui(&ws, &cwd, &[&eval[..], &["fold_laundry"]].concat());
    assert_eq!(out.status.code(), Some(1));
    let line = failure_line(&out);
    assert!(
        line.contains("--task fold_laundry") && line.contains("bundles: policies/close_drawer"),
        "{line}"
    );
    // Headless: the planned task's missing bundle is the run's error, not scripted holds.
    let out = rollout(&ws, &cwd, &[]);
    assert_eq!(out.status.code(), Some(1), "{}", stderr(&out));
    let line = failure_line(&out);
    assert!(
        line.contains("no policy bundle for put_rubbish_in_bin")
            && line.contains("bundles: policies/close_drawer"),
        "{line}"
    );
}

#[test]
fn a_bundle_that_cannot_load_fails_the_headless_run_with_one_line() {
    let Some(default) = shipped() else {
        eprintln!("skipped: no shipped policy");
        return;
    };
    let ws = Workspace::new();
    // A truncated denoiser.onnx.
    let truncated = ws.dir.path().join("truncated");
    copy_bundle(&default, &truncated);
    let onnx = truncated.join("denoiser.onnx");
    let bytes = std::fs::read(&onnx).expect("denoiser");
    std::fs::write(&onnx, &bytes[..bytes.len() / 2]).expect("truncate");
    // A policy.json whose action dimension does not fit its (relative: 7) actions.
    let wrong_dim = ws.dir.path().join("wrong-dim");
    copy_bundle(&default, &wrong_dim);
    edit_policy_json(&wrong_dim, |v| v["dims"]["action"] = 8.into());

    for (dir, names) in [
        (&truncated, ["denoiser.onnx", "not a usable ONNX graph"]),
        (
            &wrong_dim,
            ["policy.json", "field `dims.action`: expected 7"],
        ),
    ] {
        let dir_s = dir.display().to_string();
        let out = rollout(&ws, &workspace_root(), &["--policy", &dir_s]);
        let log = stderr(&out);
        assert_eq!(out.status.code(), Some(1), "{log}");
        assert!(!String::from_utf8_lossy(&out.stdout).contains("script ok"));
        let line = failure_line(&out);
        for n in names {
            assert!(line.contains(n), "{n} not in {line}");
        }
        assert!(line.contains(&dir_s), "{line}");
        // The load error is the first one, and no step ran in its place.
        assert!(line.contains("first: line 0: policy bundle"), "{line}");
        assert!(!log.contains("ran 3 steps"), "{log}");
        assert!(log.contains("no policy to run"), "{log}");
    }
    // The wrong dimension names what was expected and found.
    let out = rollout(
        &ws,
        &workspace_root(),
        &["--policy", &wrong_dim.display().to_string()],
    );
    assert!(
        failure_line(&out).contains("found 8"),
        "{}",
        failure_line(&out)
    );
}

#[test]
fn a_bundle_trained_on_other_objects_refuses_the_plan_in_one_line() {
    let Some(default) = shipped() else {
        eprintln!("skipped: no shipped policy");
        return;
    };
    let ws = Workspace::new();
    let with_observes = |name: &str, objects: &[&str]| {
        let dir = ws.dir.path().join(name);
        copy_bundle(&default, &dir);
        edit_policy_json(&dir, |v| {
            v["observes"] = serde_json::json!({ "put_rubbish_in_bin": objects })
        });
        dir.display().to_string()
    };
    // Trained on the rubbish's points alone: the plan's rubbish + bin points are refused.
    let narrow = with_observes("narrow", &["rubbish"]);
    let out = rollout(&ws, &workspace_root(), &["--policy", &narrow]);
    assert_eq!(out.status.code(), Some(1), "{}", stderr(&out));
    let line = failure_line(&out);
    assert!(
        line.contains("was trained observing put_rubbish_in_bin: rubbish, but this plan's objects are rubbish, bin"),
        "{line}"
    );
    assert!(!stderr(&out).contains("ran 3 steps"), "{}", stderr(&out));
    // The same objects in another order are the same observation: it runs.
    let same = with_observes("same", &["bin", "rubbish"]);
    let out = rollout(&ws, &workspace_root(), &["--policy", &same]);
    assert_ok(&out);
    assert!(stderr(&out).contains("ran 3 steps"), "{}", stderr(&out));
}

/// The demonstration of `generate --task put_item_in_drawer --seed 0 EXTRA…` in a fresh store.
fn one_demonstration(extra: &[&str]) -> (sadp_core::EpisodeMeta, Vec<sadp_sessions::StepRecord>) {
    let ws = Workspace::new();
    let mut args = vec![
        "generate",
        "--task",
        "put_item_in_drawer",
        "--episodes",
        "1",
        "--quiet",
    ];
    args.extend(extra);
    assert_ok(&tui(&ws, &workspace_root(), &args));
    let files: Vec<PathBuf> = std::fs::read_dir(ws.data().join("episodes"))
        .expect("episodes/")
        .map(|e| e.expect("entry").path())
        .collect();
    assert_eq!(files.len(), 1, "{files:?}");
    let reader = EpisodeReader::open(&files[0]).expect("episode");
    (reader.meta().clone(), reader.read_steps().expect("steps"))
}

#[test]
fn generate_observe_records_the_named_objects_and_the_same_motion() {
    let (all_meta, all) = one_demonstration(&[]);
    let (meta, some) = one_demonstration(&["--observe", "handle,item,drawer"]);
    assert!(
        all_meta.plan.objects.contains(&"cabinet".to_owned()),
        "{:?}",
        all_meta.plan.objects
    );
    assert_eq!(
        meta.plan.objects,
        ["item", "drawer", "handle"],
        "in the plan's order"
    );
    assert_eq!(meta.plan.subgoals, all_meta.plan.subgoals);
    // What is observed does not change what the script does; the cabinet's points are gone.
    assert_eq!(some.len(), all.len());
    assert!(
        some.iter()
            .zip(&all)
            .all(|(a, b)| a.frame.action == b.frame.action && a.frame.proprio == b.frame.proprio)
    );
    assert_ne!(some[0].target_points, all[0].target_points);
    // An object the plan does not name is one line, and nothing is recorded.
    let ws = Workspace::new();
    let out = tui(
        &ws,
        &workspace_root(),
        &[
            "generate",
            "--task",
            "put_item_in_drawer",
            "--episodes",
            "1",
            "--observe",
            "item,lid",
        ],
    );
    assert_eq!(out.status.code(), Some(1));
    assert_eq!(
        failure_line(&out),
        "sadp-tui: --observe lid: not an object of the plan (its objects: item, drawer, handle, cabinet)"
    );
    assert!(
        !ws.data().join("episodes").exists()
            || std::fs::read_dir(ws.data().join("episodes"))
                .unwrap()
                .next()
                .is_none()
    );
}
