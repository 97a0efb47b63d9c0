//! The arm path through the real binaries (`sadp-tui --robot ur5e` against the real `sadp-ursim`
//! with the simulator's world embedded and its Robotiq gripper server): `eval` over several tasks
//! in one run, a bundle refused in one line on a gripper that reports only its command,
//! `generate --robot ur5e` recording demonstrations through the driver, and its refusal where
//! no scene can answer the executor's privileged queries.

use std::process::{Command, Output};

use sadp_e2e::ursim::Emulator;
use sadp_e2e::{Workspace, sadp_tui, workspace_root};
use sadp_sessions::{EpisodeReader, Store};

fn start() -> Emulator {
    Emulator::start(44_000)
}

fn tui(ws: &Workspace) -> Command {
    let mut cmd = Command::new(sadp_tui());
    cmd.arg("--store")
        .arg(ws.data())
        .current_dir(workspace_root());
    cmd
}

fn output(mut cmd: Command) -> Output {
    cmd.output().expect("run sadp-tui")
}

fn shipped(task: &str) -> bool {
    let ok = workspace_root()
        .join("policies")
        .join(task)
        .join("policy.json")
        .is_file();
    if !ok {
        eprintln!("skipped: no shipped policy for {task}");
    }
    ok
}

/// `eval --robot ur5e` against `emu` with one variable changed: it must fail; its last line and
/// its whole log.
fn refused_eval(
    ws: &Workspace,
    emu: &Emulator,
    (key, value): (&str, &str),
    extra: &[&str],
) -> (String, String) {
    let mut cmd = tui(ws);
    cmd.args(["--robot", "ur5e", "eval", "--task", "put_rubbish_in_bin"])
        .args(["--episodes", "1", "--seeds", "1", "--max-steps", "2"])
        .args(extra);
    let mut cmd = emu.with_env(cmd);
    cmd.env(key, value);
    let out = output(cmd);
    let log = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(!out.status.success(), "{log}");
    let last = log.lines().rfind(|l| !l.trim().is_empty());
    (last.unwrap_or_default().to_owned(), log)
}

#[test]
fn eval_on_ursim_runs_task_after_task_and_refuses_a_command_only_gripper() {
    if !shipped("put_rubbish_in_bin") || !shipped("slide_block_to_target") {
        return;
    }
    let emu = start();
    let ws = Workspace::new();
    let json = ws.dir.path().join("eval.json");
    let mut cmd = tui(&ws);
    cmd.args(["--robot", "ur5e", "eval"])
        .args(["--task", "put_rubbish_in_bin,slide_block_to_target"])
        .args(["--episodes", "1", "--seeds", "1", "--max-steps", "4"])
        .arg("--out")
        .arg(ws.dir.path().join("report"))
        .arg("--json")
        .arg(&json);
    let out = output(emu.with_env(cmd));
    let log = String::from_utf8_lossy(&out.stderr);
    // Before: the second task's reset asked the new scene for the first task's objects
    // ("unknown target object \"rubbish\" in this scene").
    assert!(out.status.success(), "{log}");
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).expect("eval json")).expect("json");
    let tasks = v["tasks"].as_array().expect("tasks");
    assert_eq!(tasks.len(), 2, "{v}");
    assert_eq!(tasks[1]["task"], "slide_block_to_target", "{v}");

    // The shipped bundles were trained on the fingers' measured opening: a gripper on a
    // digital output reports only its command, and the bundle is refused in one line.
    let (last, log) = refused_eval(&ws, &emu, ("SADP_UR_GRIPPER", "digital"), &[]);
    assert!(
        last.contains("observation.gripper") && last.contains("SADP_UR_GRIPPER=robotiq"),
        "{log}"
    );

    // Target points that are not the emulator's scene: nothing judges the rollout, refused in
    // one line before the first episode.
    let (last, log) = refused_eval(&ws, &emu, ("SADP_UR_POINTS", "none"), &[]);
    assert!(
        last.contains("no judge sees this robot's scene") && last.contains("SADP_UR_POINTS=ursim"),
        "{log}"
    );

    // The scripted operator needs the simulator's object poses: refused before the first
    // episode through the arm, even with the emulator's judge.
    let (last, log) = refused_eval(
        &ws,
        &emu,
        ("SADP_UR_POINTS", "ursim"),
        &["--record", "--take-over", "scripted"],
    );
    assert!(
        last.contains("needs the simulator's privileged scene"),
        "{log}"
    );
}

#[test]
fn generate_through_ursim_records_ur5e_demonstrations_and_refuses_without_a_scene() {
    let ws = Workspace::new();
    // Without the emulator's scene (SADP_UR_POINTS=ursim) the executor has no privileged view.
    let mut cmd = tui(&ws);
    cmd.args([
        "--robot",
        "ur5e",
        "generate",
        "--task",
        "put_rubbish_in_bin",
    ])
    .args(["--episodes", "1", "--quiet"])
    .env("SADP_UR_POINTS", "none");
    let out = output(cmd);
    let log = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{log}");
    assert!(log.contains("SADP_UR_POINTS=ursim"), "{log}");
    assert_eq!(log.trim().lines().count(), 1, "one line: {log}");

    let emu = start();
    let mut cmd = tui(&ws);
    cmd.args([
        "--robot",
        "ur5e",
        "generate",
        "--task",
        "put_rubbish_in_bin",
    ])
    .args(["--episodes", "1", "--seed", "3", "--quiet"]);
    let out = output(emu.with_env(cmd));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("kept 1 / 1 attempted"), "{stdout}");
    assert!(stdout.contains("on ur5e"), "{stdout}");
    let files = ws.episode_files();
    assert_eq!(files.len(), 1, "{files:?}");
    let reader = EpisodeReader::open(&files[0]).expect("episode opens");
    assert_eq!(reader.meta().robot_kind, "ur5e");
    assert_eq!(reader.meta().success, Some(true));
    let steps = reader.read_steps().expect("steps");
    assert!(
        steps.len() > 40,
        "a whole demonstration: {} steps",
        steps.len()
    );
    // The fingers' measured opening: closed on the rubbish, not on nothing.
    let held = steps
        .iter()
        .map(|s| s.frame.proprio[19])
        .filter(|g| *g > 0.05 && *g < 0.9)
        .count();
    assert!(held > 5, "frames holding the rubbish: {held}");
    let store = Store::open(&ws.data()).expect("store");
    let eps = store.episodes().expect("episodes");
    assert_eq!(eps.len(), 1);
}
