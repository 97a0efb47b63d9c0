//! Headless SADP rollouts against the real `sadp-ursim` binary with the simulator's
//! `put_rubbish_in_bin` embedded (`--robot ur5e`, `SADP_UR_POINTS=ursim`): the same script run on
//! `--robot sim` and on the emulator gives episodes that agree (start pose, TCP path, target
//! points), an emulator killed mid-rollout is reported in one line with the frames recorded
//! so far saved, and a SIGTERM mid-run stops the arm and registers the episode before sadp-tui
//! exits. Every emulator and workstation process is killed by a guard, even on failure.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{ChildStderr, Command, Output, Stdio};
use std::time::{Duration, Instant};

use sadp_core::FrameSource;
use sadp_e2e::ursim::{Emulator, Killed};
use sadp_e2e::{Workspace, assert_ok, sadp_tui, workspace_root};
use sadp_sessions::{EpisodeReader, StepRecord, Store};

/// Rollout (scripted hold steps, no policy bundle), then a teleop demonstration that moves the
/// arm down, closes the gripper, lifts and moves sideways; both saved.
const SCRIPT: &str = r#"
set_task "put the rubbish in the bin"
plan
plan_accept
step 8
save_episode
teleop_start
twist 0.0 0.0 -0.05 0 0 0
teleop_step 6
gripper_toggle
twist 0 0 0.05 0 0 0
teleop_step 5
twist 0.05 0.05 0 0 0 0
teleop_step 8
teleop_finish
quit
"#;

/// `sadp-tui` headless against `emu`, with `script` in `ws`.
fn tui(emu: &Emulator, ws: &Workspace, name: &str, script: &str) -> Command {
    emu.with_env(tui_command(ws, name, script, "ur5e"))
}

fn start() -> Emulator {
    Emulator::start(20_000)
}

/// The headless command `Workspace::run_script` builds, for any robot and environment.
fn tui_command(ws: &Workspace, name: &str, script: &str, robot: &str) -> Command {
    // Scripted steps: no policy bundle (as in the other end-to-end flows).
    tui_command_with(ws, name, script, robot, None)
}

/// [`tui_command`] with the policy bundle `policy` (None: `--no-policy`).
fn tui_command_with(
    ws: &Workspace,
    name: &str,
    script: &str,
    robot: &str,
    policy: Option<&Path>,
) -> Command {
    let path = ws.dir.path().join(format!("{name}.script"));
    std::fs::write(&path, script).expect("write script");
    let mut cmd = Command::new(sadp_tui());
    cmd.arg("--store")
        .arg(ws.data())
        .arg("--headless")
        .arg("--script")
        .arg(&path)
        .arg("--snapshots")
        .arg(ws.snapshots())
        .arg("--robot")
        .arg(robot)
        .args(match policy {
            Some(p) => vec!["--policy".as_ref(), p.as_os_str()],
            None => vec![std::ffi::OsStr::new("--no-policy")],
        })
        .current_dir(workspace_root());
    cmd
}

fn output(mut cmd: Command) -> Output {
    cmd.output().expect("run sadp-tui")
}

/// The rollout episode and the teleop demonstration of a run of [`SCRIPT`].
fn episodes(ws: &Workspace) -> (Vec<StepRecord>, Vec<StepRecord>, Vec<PathBuf>) {
    let files = ws.episode_files();
    assert_eq!(files.len(), 2, "{files:?}");
    let read = |p: &Path| {
        let r = EpisodeReader::open(p).expect("episode readable");
        assert!(!r.is_interrupted(), "{} closed", p.display());
        r.read_steps().expect("steps decode")
    };
    let teleop = files
        .iter()
        .find(|f| f.to_string_lossy().contains("teleop"))
        .expect("a teleop episode");
    let rollout = files.iter().find(|f| *f != teleop).expect("a rollout");
    (read(rollout), read(teleop), files.clone())
}

fn dist(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    (0..3).map(|i| (a[i] - b[i]).powi(2)).sum::<f64>().sqrt()
}

fn commanded(s: &StepRecord) -> [f64; 3] {
    [0, 1, 2].map(|i| f64::from(s.frame.action[i]))
}

fn worst_point_gap(a: &StepRecord, b: &StepRecord) -> f64 {
    assert_eq!(a.target_points.len(), b.target_points.len());
    a.target_points
        .iter()
        .zip(&b.target_points)
        .map(|(p, q)| dist(&p.map(f64::from), &q.map(f64::from)))
        .fold(0.0, f64::max)
}

#[test]
fn rollout_and_teleop_on_ursim_run_as_on_the_simulator() {
    let emu = start();
    let ws = Workspace::new();
    let out = output(tui(&emu, &ws, "ursim", SCRIPT));
    assert_ok(&out);
    let (rollout, teleop, files) = episodes(&ws);

    // The simulator, same script.
    let sim_ws = Workspace::new();
    let sim_out = output(tui_command(&sim_ws, "sim", SCRIPT, "sim"));
    assert_ok(&sim_out);
    let (sim_rollout, sim_teleop, _) = episodes(&sim_ws);

    // Rollout: 8 scripted hold steps; the arm stays at the simulator's start pose.
    assert_eq!(rollout.len(), 8);
    assert_eq!(sim_rollout.len(), 8);
    let meta = EpisodeReader::open(&files[0]).expect("open").meta().clone();
    assert_eq!(meta.scene, "put_rubbish_in_bin");
    for (u, s) in rollout.iter().zip(&sim_rollout) {
        assert_eq!(u.frame.source, FrameSource::Script);
        assert_eq!(u.frame.proprio.len(), 20);
        assert!(
            dist(&u.tcp.position, &s.tcp.position) < 1e-3,
            "step {}: ursim TCP {:?}, simulator {:?}",
            u.frame.step,
            u.tcp.position,
            s.tcp.position
        );
        assert!(
            !u.target_points.is_empty(),
            "points from the embedded scene"
        );
        // The embedded world settles under gravity like the simulator's.
        let gap = worst_point_gap(u, s);
        assert!(
            gap < 5e-3,
            "step {}: points differ by {gap} m",
            u.frame.step
        );
    }

    // Teleop: 6 + 1 (gripper) + 5 + 8 steps; the TCP follows the commanded twist.
    assert_eq!(teleop.len(), 20);
    assert_eq!(sim_teleop.len(), 20);
    assert!(teleop.iter().all(|s| s.frame.source == FrameSource::Teleop));
    for w in teleop.windows(2) {
        let gap = dist(&w[1].tcp.position, &commanded(&w[0]));
        assert!(
            gap < 1.5e-3,
            "step {}: TCP {:?} is {gap} m from the command {:?}",
            w[1].frame.step,
            w[1].tcp.position,
            commanded(&w[0])
        );
    }
    let (z0, z6) = (teleop[0].tcp.position[2], teleop[6].tcp.position[2]);
    assert!(
        (z0 - z6 - 0.03).abs() < 2e-3,
        "6 steps down 5 mm each: {z0} → {z6}"
    );
    let (p12, p19) = (teleop[12].tcp.position, teleop[19].tcp.position);
    assert!(
        (p19[0] - p12[0] - 0.035).abs() < 2e-3,
        "x: {p12:?} → {p19:?}"
    );
    assert!(
        (p19[1] - p12[1] - 0.035).abs() < 2e-3,
        "y: {p12:?} → {p19:?}"
    );
    for (u, s) in teleop.iter().zip(&sim_teleop) {
        assert!(
            dist(&u.tcp.position, &s.tcp.position) < 2e-3,
            "step {}: ursim {:?} vs simulator {:?}",
            u.frame.step,
            u.tcp.position,
            s.tcp.position
        );
        assert!(!u.target_points.is_empty());
    }
    assert_eq!(teleop[6].frame.action[7], 0.0, "gripper closed at frame 6");

    // The store has both, recorded on the ur5e.
    let store = Store::open(&ws.data()).expect("store");
    let eps = store.episodes().expect("episodes");
    assert_eq!(eps.len(), 2);
    let mut frames: Vec<u32> = eps.iter().map(|e| e.n_frames).collect();
    frames.sort();
    assert_eq!(frames, vec![8, 20]);
    for f in &files {
        let meta = EpisodeReader::open(f).expect("open").meta().clone();
        assert_eq!(meta.robot_kind, "ur5e", "{}", f.display());
    }
}

/// Reads `sadp-tui`'s status lines until one contains `marker`; returns what it read.
fn read_until(stderr: &mut BufReader<ChildStderr>, marker: &str) -> String {
    let mut seen = String::new();
    loop {
        let mut line = String::new();
        let n = stderr.read_line(&mut line).expect("read sadp-tui stderr");
        seen.push_str(&line);
        if n == 0 || line.contains(marker) {
            return seen;
        }
    }
}

#[test]
fn emulator_killed_mid_rollout_is_reported_and_the_episode_is_saved() {
    let mut emu = start();
    let ws = Workspace::new();
    let script = "set_task \"put the rubbish in the bin\"\nplan\nplan_accept\nstep 4\n\
                  step 100000\nsave_episode\nquit\n";
    let mut cmd = tui(&emu, &ws, "killed", script);
    cmd.stdout(Stdio::null()).stderr(Stdio::piped());
    let mut tui = Killed(cmd.spawn().expect("spawn sadp-tui"));
    let mut stderr = BufReader::new(tui.0.stderr.take().expect("stderr"));
    let before = read_until(&mut stderr, "ran 4 steps");
    assert!(before.contains("ran 4 steps"), "{before}");
    // Line 5's long run is going: the controller disappears under it.
    emu.kill();
    let mut after = String::new();
    let _ = std::io::Read::read_to_string(&mut stderr, &mut after);
    let status = tui.0.wait().expect("sadp-tui exits");
    let log = format!("{before}{after}");
    assert!(!log.contains("panicked"), "{log}");
    assert!(!status.success(), "the script reports the error: {log}");
    let errors: Vec<&str> = log
        .lines()
        .filter(|l| l.starts_with("[line 5] error:"))
        .collect();
    assert_eq!(
        errors.len(),
        1,
        "one line for the dropped connection: {log}"
    );
    assert!(errors[0].contains("connection"), "{}", errors[0]);
    assert!(
        log.contains("[line 5] info: stopped by an error after"),
        "{log}"
    );

    // The frames recorded before the drop are saved and registered.
    let files = ws.episode_files();
    assert_eq!(files.len(), 1, "{files:?}");
    let reader = EpisodeReader::open(&files[0]).expect("saved episode opens");
    assert!(!reader.is_interrupted(), "save_episode closed it");
    let n = reader.n_frames();
    assert!(n >= 4, "at least the first run's 4 frames: {n}");
    let steps = reader.read_steps().expect("steps");
    assert_eq!(steps.len() as u64, n);
    assert!(steps.iter().all(|s| !s.target_points.is_empty()));
    let store = Store::open(&ws.data()).expect("store");
    let eps = store.episodes().expect("episodes");
    assert_eq!(eps.len(), 1);
    assert_eq!(u64::from(eps[0].n_frames), n);
}

#[test]
fn the_shipped_policy_drives_ursim_like_the_simulator() {
    let policy = workspace_root().join("policies").join("put_rubbish_in_bin");
    if !policy.join("policy.json").is_file() {
        eprintln!("skipped: no shipped policy at {}", policy.display());
        return;
    }
    let emu = start();
    let ws = Workspace::new();
    let script = "set_task \"put the rubbish in the bin\"\nplan\nplan_accept\nstep 12\n\
                  save_episode\nquit\n";
    let out = output(emu.with_env(tui_command_with(
        &ws,
        "policy",
        script,
        "ur5e",
        Some(&policy),
    )));
    let log = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{log}");
    assert!(log.contains("ran 12 steps"), "{log}");
    let files = ws.episode_files();
    assert_eq!(files.len(), 1, "{files:?}");
    let steps = EpisodeReader::open(&files[0])
        .expect("episode opens")
        .read_steps()
        .expect("steps decode");
    assert_eq!(steps.len(), 12);
    for s in &steps {
        assert_eq!(s.frame.source, FrameSource::Policy, "step {}", s.frame.step);
        let p = s.frame.p_t.expect("the bundle's head scores every step");
        assert!((0.0..=1.0).contains(&p), "p_t {p}");
        assert!(
            !s.target_points.is_empty(),
            "points from the embedded scene"
        );
    }
    // The arm follows the policy: the TCP leaves the start pose.
    let start = steps[0].tcp.position;
    let moved = steps
        .iter()
        .map(|s| dist(&s.tcp.position, &start))
        .fold(0.0, f64::max);
    assert!(moved > 0.01, "the TCP moved {moved} m");
}

#[test]
fn eval_on_ursim_is_judged_by_the_embedded_scene() {
    let policy = workspace_root().join("policies").join("put_rubbish_in_bin");
    if !policy.join("policy.json").is_file() {
        eprintln!("skipped: no shipped policy at {}", policy.display());
        return;
    }
    let emu = start();
    let ws = Workspace::new();
    let json = ws.dir.path().join("eval.json");
    let mut cmd = Command::new(sadp_tui());
    cmd.arg("--store")
        .arg(ws.data())
        .args(["eval", "--robot", "ur5e", "--task", "put_rubbish_in_bin"])
        .args(["--episodes", "1", "--seeds", "1", "--max-steps", "5"])
        .arg("--policy")
        .arg(&policy)
        .arg("--out")
        .arg(ws.dir.path().join("report"))
        .arg("--json")
        .arg(&json)
        .current_dir(workspace_root());
    let out = output(emu.with_env(cmd));
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).expect("eval json")).expect("json");
    assert_eq!(v["robot"], "ur5e");
    let seed = &v["tasks"][0]["seeds"][0];
    assert_eq!(seed["episodes"], 1, "{v}");
    assert!(seed["successes"].as_u64().is_some_and(|s| s <= 1), "{v}");
}

#[test]
fn sigterm_mid_run_stops_the_arm_and_registers_the_episode() {
    let emu = start();
    let ws = Workspace::new();
    let script = "set_task \"put the rubbish in the bin\"\nplan\nplan_accept\nstep 4\n\
                  step 100000\nsave_episode\nquit\n";
    // The shipped policy moves the arm when it is there; scripted hold steps otherwise.
    let policy = workspace_root().join("policies").join("put_rubbish_in_bin");
    let mut cmd = if policy.join("policy.json").is_file() {
        emu.with_env(tui_command_with(
            &ws,
            "sigterm",
            script,
            "ur5e",
            Some(&policy),
        ))
    } else {
        tui(&emu, &ws, "sigterm", script)
    };
    cmd.stdout(Stdio::null()).stderr(Stdio::piped());
    let mut tui = Killed(cmd.spawn().expect("spawn sadp-tui"));
    let mut stderr = BufReader::new(tui.0.stderr.take().expect("stderr"));
    let before = read_until(&mut stderr, "ran 4 steps");
    assert!(before.contains("ran 4 steps"), "{before}");
    // Line 5's long run is going on the controller.
    let running = emu.control().status();
    assert!(running.program_running, "{}", running.raw);
    let pid = tui.0.id().to_string();
    let kill = Command::new("kill").args(["-TERM", &pid]).status();
    assert!(kill.is_ok_and(|s| s.success()), "kill -TERM {pid}");
    let deadline = Instant::now() + Duration::from_secs(60);
    let status = loop {
        if let Some(status) = tui.0.try_wait().expect("wait") {
            break status;
        }
        assert!(
            Instant::now() < deadline,
            "sadp-tui did not exit after SIGTERM"
        );
        std::thread::sleep(Duration::from_millis(20));
    };
    let mut after = String::new();
    let _ = std::io::Read::read_to_string(&mut stderr, &mut after);
    let log = format!("{before}{after}");
    assert!(!log.contains("panicked"), "{log}");
    // An orderly exit with one line (not death by the signal, not the grace-period exit).
    assert_eq!(status.code(), Some(1), "{status}: {log}");
    assert!(
        log.contains("sadp-tui: SIGTERM: the arm was stopped and the open episode saved"),
        "{log}"
    );
    assert!(!log.contains("exiting now"), "{log}");

    // The arm: the program was stopped from the dashboard and the joints are at rest.
    let stopped = emu.control().status();
    assert!(!stopped.program_running, "{}", stopped.raw);
    assert!(
        stopped.raw.contains("stopped from the dashboard"),
        "{}",
        stopped.raw
    );
    std::thread::sleep(Duration::from_millis(200));
    let later = emu.control().status();
    assert_eq!(stopped.q, later.q, "joints at rest");

    // The episode: closed and registered with every frame recorded.
    let files = ws.episode_files();
    assert_eq!(files.len(), 1, "{files:?}");
    let reader = EpisodeReader::open(&files[0]).expect("episode opens");
    assert!(!reader.is_interrupted(), "closed before the exit");
    let n = reader.n_frames();
    assert!(n >= 4, "at least the first run's 4 frames: {n}");
    let store = Store::open(&ws.data()).expect("store");
    let eps = store.episodes().expect("episodes");
    assert_eq!(eps.len(), 1, "registered before the exit");
    assert_eq!(u64::from(eps[0].n_frames), n);
}
