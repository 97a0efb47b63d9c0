//! The binaries run from any folder (issue 18 items 4 and 5): from an empty working directory a
//! headless rollout finds the shipped policy and the text encoder through the asset roots (the
//! source tree this build came from), never the working directory; `eval` leaves that directory
//! empty (its report goes under the store); `RUST_LOG=debug` prints log lines on stderr; and
//! `sadp-ursim --version` answers.

use std::path::Path;
use std::process::{Command, Output};

use sadp_core::FrameSource;
use sadp_e2e::{Workspace, assert_ok, sadp_tui, sadp_ursim, workspace_root};
use sadp_sessions::EpisodeReader;

const ROLLOUT: &str = r#"
set_task "put the rubbish in the bin"
plan
plan_accept
step 3
save_episode
quit
"#;

/// An empty folder to run in.
fn empty_cwd(ws: &Workspace) -> std::path::PathBuf {
    let dir = ws.dir.path().join("cwd");
    std::fs::create_dir_all(&dir).expect("cwd");
    dir
}

/// The names in `dir`.
fn entries(dir: &Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .expect("read cwd")
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect()
}

/// `sadp-tui --store DATA ARGS…` in `cwd`, with no asset, store or log setting inherited.
fn tui(ws: &Workspace, cwd: &Path, args: &[&str], rust_log: Option<&str>) -> Output {
    let mut cmd = ws.tui();
    cmd.args(args).current_dir(cwd);
    if let Some(filter) = rust_log {
        cmd.env("RUST_LOG", filter);
    }
    cmd.output().expect("run sadp-tui")
}

fn shipped_policy() -> bool {
    workspace_root()
        .join("policies/put_rubbish_in_bin/policy.json")
        .is_file()
        && workspace_root()
            .join("models/text-encoder/encoder.json")
            .is_file()
}

#[test]
fn a_headless_rollout_from_an_empty_folder_runs_the_shipped_policy() {
    if !shipped_policy() {
        eprintln!("skipped: no shipped policy or text encoder (make setup)");
        return;
    }
    let ws = Workspace::new();
    let cwd = empty_cwd(&ws);
    let script = ws.dir.path().join("rollout.script");
    std::fs::write(&script, ROLLOUT).expect("script");
    let script = script.display().to_string();
    let out = tui(
        &ws,
        &cwd,
        &["--headless", "--script", &script, "--robot", "sim"],
        None,
    );
    assert_ok(&out);
    let files = ws.episode_files();
    assert_eq!(files.len(), 1, "{files:?}");
    let reader = EpisodeReader::open(&files[0]).expect("episode");
    assert!(
        reader.meta().policy.is_some(),
        "the episode names the bundle that ran"
    );
    let steps = reader.read_steps().expect("steps");
    assert_eq!(steps.len(), 3);
    assert!(
        steps.iter().all(|s| s.frame.source == FrameSource::Policy),
        "policy frames, not scripted holds: {:?}",
        steps.iter().map(|s| s.frame.source).collect::<Vec<_>>()
    );
    assert_eq!(
        entries(&cwd),
        Vec::<String>::new(),
        "the folder stays empty"
    );
}

#[test]
fn eval_leaves_the_folder_empty_and_rust_log_prints_log_lines() {
    if !shipped_policy() {
        eprintln!("skipped: no shipped policy or text encoder (make setup)");
        return;
    }
    let ws = Workspace::new();
    let cwd = empty_cwd(&ws);
    let eval = [
        "eval",
        "--task",
        "open_drawer",
        "--episodes",
        "1",
        "--seeds",
        "0",
        "--max-steps",
        "2",
    ];
    let out = tui(&ws, &cwd, &eval, Some("debug"));
    assert_ok(&out);
    assert_eq!(
        entries(&cwd),
        Vec::<String>::new(),
        "eval wrote into the cwd"
    );
    let report = ws.data().join("reports/eval/eval.md");
    assert!(report.is_file(), "the report goes under the store");
    // The simulator's subgoal predicates say where each episode got to (two steps: not far).
    let text = std::fs::read_to_string(&report).expect("report");
    assert!(
        text.contains("## Where episodes got to") && text.contains("| open_drawer | 1 | "),
        "{text}"
    );
    assert!(
        text.contains("| open_drawer | end | (plan finished) | | 0 |"),
        "{text}"
    );
    let log = String::from_utf8_lossy(&out.stderr);
    assert!(
        log.lines()
            .any(|l| l.contains("DEBUG") && l.contains("asset roots")),
        "RUST_LOG=debug prints debug lines:\n{log}"
    );
    // Without RUST_LOG, no debug lines.
    let out = tui(&ws, &cwd, &eval, None);
    assert_ok(&out);
    let log = String::from_utf8_lossy(&out.stderr);
    assert!(!log.contains("DEBUG"), "{log}");
    assert_eq!(entries(&cwd), Vec::<String>::new());
}

#[test]
fn eval_record_keeps_every_rollout_in_the_store_with_its_verdict() {
    if !shipped_policy() {
        eprintln!("skipped: no shipped policy or text encoder (make setup)");
        return;
    }
    let ws = Workspace::new();
    let cwd = empty_cwd(&ws);
    let json = ws.dir.path().join("eval.json");
    let json_s = json.display().to_string();
    let eval = [
        "eval",
        "--task",
        "close_drawer",
        "--episodes",
        "2",
        "--seeds",
        "3",
        "--max-steps",
        "4",
        "--record",
        "--json",
        &json_s,
    ];
    let out = tui(&ws, &cwd, &eval, None);
    assert_ok(&out);
    let stdout = String::from_utf8_lossy(&out.stdout);
    // Four steps do not shut a drawer: both scenes failed, and the summary names them.
    assert!(
        stdout.contains("close_drawer: 2 of 2 failed, scenes 300000, 300001"),
        "{stdout}"
    );
    assert!(stdout.contains("recorded: 2 episodes in "), "{stdout}");
    // They are recorded: no hint to rerun with --record.
    assert!(
        !stdout.contains("the same command with --record"),
        "{stdout}"
    );
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).expect("json")).expect("json");
    let episodes = v["tasks"][0]["episodes"]
        .as_array()
        .expect("episodes")
        .clone();
    assert_eq!(episodes.len(), 2, "{episodes:?}");
    let store = sadp_sessions::Store::open(&ws.data()).expect("store");
    let records = store.episodes().expect("episodes");
    assert_eq!(records.len(), 2, "every rollout is registered");
    for (e, scene) in episodes.iter().zip([300_000u64, 300_001]) {
        assert_eq!(e["scene"], scene);
        assert_eq!(e["success"], false);
        assert_eq!(e["steps"], 4);
        let file = Path::new(e["file"].as_str().expect("file"));
        let rec = records
            .iter()
            .find(|r| r.path == file)
            .unwrap_or_else(|| panic!("{} is not in the store", file.display()));
        assert_eq!(rec.meta.seed, scene);
        assert_eq!(rec.meta.success, Some(false), "the judge's verdict");
        assert!(rec.meta.policy.is_some(), "the bundle that ran is named");
        assert_eq!(rec.n_frames, 4);
        let labels = store
            .latest_labels(rec.id)
            .expect("labels")
            .expect("a revision");
        assert_eq!(labels.labels.n_frames(), 4);
        let steps = EpisodeReader::open(file)
            .expect("mcap")
            .read_steps()
            .expect("steps");
        assert!(
            steps
                .iter()
                .all(|s| s.frame.source == FrameSource::Policy && s.frame.p_t.is_some()),
            "policy frames with their continuation score"
        );
    }
    assert_eq!(entries(&cwd), Vec::<String>::new());
}

#[test]
fn an_empty_asset_folder_and_no_shipped_bundle_is_one_line() {
    // A bundle choice with nothing shipped in the --assets folder names where it looked.
    let ws = Workspace::new();
    let assets = ws.dir.path().join("assets");
    std::fs::create_dir_all(assets.join("policies")).expect("policies/");
    let cwd = empty_cwd(&ws);
    let assets_s = assets.display().to_string();
    let out = tui(
        &ws,
        &cwd,
        &[
            "--assets",
            &assets_s,
            "eval",
            "--task",
            "open_drawer",
            "--episodes",
            "1",
        ],
        None,
    );
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(
        err.contains("no policy bundle for open_drawer") && err.contains(&assets_s),
        "{err}"
    );
    assert_eq!(entries(&cwd), Vec::<String>::new());
}

#[test]
fn sadp_ursim_and_sadp_tui_answer_version() {
    for bin in [sadp_ursim(), sadp_tui()] {
        let out = Command::new(&bin)
            .arg("--version")
            .output()
            .expect("run --version");
        assert!(out.status.success(), "{}", bin.display());
        let text = String::from_utf8_lossy(&out.stdout);
        let name = bin.file_name().unwrap_or_default().to_string_lossy();
        assert_eq!(
            text.trim(),
            format!("{name} {}", env!("CARGO_PKG_VERSION")),
            "{text}"
        );
    }
}
