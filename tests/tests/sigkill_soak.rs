//! The SIGKILL soak (`make soak`, outside `make test`): N times (`SADP_SOAK_KILLS`, default 100)
//! a headless `sadp-tui --robot ur5e` rollout against one real `sadp-ursim` on loopback is killed
//! with SIGKILL at a random moment (uniform in `SADP_SOAK_MAX_RUN_MS`, default 6000, after its
//! first recorded step; seed `SADP_SOAK_SEED`). Each time:
//!
//! - the emulator's own state (its control port's `status`, polled as fast as it answers) gives
//!   how long after the kill, in emulated time, the program was stopped (by the servo program's
//!   RTDE watchdog: the stop reason must say so) and the joints were at rest;
//! - a restarted `sadp-tui` on the same data folder registers the episode file, and the store
//!   lists it as interrupted with every frame of the chunks the killed run had synced: the
//!   killed run logs each recorded step with the writer's durable count
//!   (`RUST_LOG=sadp_tui::workers::sink=debug`), so a loss beyond the chunk in flight is seen.
//!
//! A violation is a stop later than 150 ms, a stop not by the watchdog, fewer frames recovered
//! than were durable, more than were recorded, or the episode not registered as interrupted
//! with the frames recovered. The figures are printed as `name=value` lines; the run fails if
//! there was any violation. docs/RELIABILITY.md has the figures.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicI64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressStyle};
use sadp_e2e::ursim::{Emulator, Killed};
use sadp_e2e::{Workspace, assert_ok, sadp_tui, workspace_root};
use sadp_sessions::{EpisodeReader, EpisodeStatus, Store};

/// The acceptance bound of issue 17: the program stopped within this long after the kill.
const STOP_LIMIT_S: f64 = 0.150;
const SCRIPT: &str =
    "set_task \"put the rubbish in the bin\"\nplan\nplan_accept\nstep 100000\nquit\n";
/// The killed run's log filter: its status lines and each recorded step's durable count.
const LOG: &str = "warn,sadp_tui=info,sadp_tui::workers::sink=debug";

#[test]
#[ignore = "the SIGKILL soak: `make soak` (SADP_SOAK_KILLS, default 100)"]
fn sigkill_soak() {
    let var = |name: &str, default: u64| {
        std::env::var(name).map_or(default, |v| {
            v.parse()
                .unwrap_or_else(|_| panic!("{name}={v:?} is not a whole number"))
        })
    };
    let kills = var("SADP_SOAK_KILLS", 100);
    let max_run = Duration::from_millis(var("SADP_SOAK_MAX_RUN_MS", 6000));
    let seed = var("SADP_SOAK_SEED", 17);
    let figures = soak(kills, max_run, seed);
    for (name, value) in figures.lines() {
        println!("{name}={value}");
    }
    assert!(
        figures.violations.is_empty(),
        "{} violation(s):\n{}",
        figures.violations.len(),
        figures.violations.join("\n")
    );
}

/// The soak's short version in `make test`: three kills, the same checks.
#[test]
fn three_random_kills_lose_nothing_but_the_chunk_in_flight() {
    let figures = soak(3, Duration::from_millis(2000), 5);
    assert_eq!(figures.kills.len(), 3, "{:?}", figures.violations);
    assert!(
        figures.violations.is_empty(),
        "{}",
        figures.violations.join("\n")
    );
}

/// What one kill showed.
#[derive(Debug, Clone)]
struct Kill {
    /// Emulated seconds from the last `status` before the kill to the program stopped / the
    /// joints at rest.
    stop_s: f64,
    rest_s: f64,
    /// Steps the killed run recorded (by its log), durable among them, recovered from the file.
    written: u32,
    durable: u32,
    recovered: u32,
}

#[derive(Debug, Default)]
struct Figures {
    kills: Vec<Kill>,
    violations: Vec<String>,
}

impl Figures {
    fn lines(&self) -> Vec<(String, String)> {
        let ms = |f: fn(&Kill) -> f64| {
            let mut v: Vec<f64> = self.kills.iter().map(|k| f(k) * 1e3).collect();
            v.sort_by(f64::total_cmp);
            v
        };
        let frames = |f: fn(&Kill) -> u32| {
            let mut v: Vec<f64> = self.kills.iter().map(|k| f64::from(f(k))).collect();
            v.sort_by(f64::total_cmp);
            v
        };
        let mut out = vec![("kills".to_owned(), self.kills.len().to_string())];
        let mut add = |name: &str, sorted: &[f64], unit: &str, digits: usize| {
            for (stat, q) in [("median", 0.5), ("p99", 0.99), ("max", 1.0)] {
                out.push((
                    format!("{name}_{stat}{unit}"),
                    format!("{:.*}", digits, quantile(sorted, q)),
                ));
            }
        };
        add("stop", &ms(|k| k.stop_s), "_ms", 0);
        add("rest", &ms(|k| k.rest_s), "_ms", 0);
        add(
            "frames_lost",
            &frames(|k| k.written.saturating_sub(k.recovered)),
            "",
            0,
        );
        add(
            "in_flight",
            &frames(|k| k.written - k.durable.min(k.written)),
            "",
            0,
        );
        add("frames_recorded", &frames(|k| k.written), "", 0);
        add("frames_durable", &frames(|k| k.durable), "", 0);
        out.push((
            "frames_recovered_total".to_owned(),
            self.kills
                .iter()
                .map(|k| u64::from(k.recovered))
                .sum::<u64>()
                .to_string(),
        ));
        out.push(("violations".to_owned(), self.violations.len().to_string()));
        out
    }
}

/// Nearest-rank quantile of sorted values (0 when empty).
fn quantile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return 0.0;
    }
    let rank = ((q * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len());
    sorted[rank - 1]
}

/// splitmix64: the kill times, reproducible from the seed.
struct Rng(u64);

impl Rng {
    fn next_f64(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64
    }
}

fn soak(kills: u64, max_run: Duration, seed: u64) -> Figures {
    let emu = Emulator::start(40_000);
    let ws = Workspace::new();
    let policy = workspace_root().join("policies").join("put_rubbish_in_bin");
    let policy = policy.join("policy.json").is_file().then_some(policy);
    let script = ws.dir.path().join("rollout.script");
    std::fs::write(&script, SCRIPT).expect("write script");
    let mut rng = Rng(seed);
    let mut figures = Figures::default();
    let bar = ProgressBar::new(kills);
    bar.set_style(
        ProgressStyle::with_template("soak {bar:30} {pos}/{len} kills {msg} {elapsed}/{eta}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    for i in 0..kills {
        let delay = max_run.mul_f64(rng.next_f64());
        match kill_once(&emu, &ws, &script, policy.as_deref(), delay) {
            Ok((kill, problems)) => {
                bar.set_message(format!(
                    "stop {:.0} ms, {} of {} frames recovered",
                    kill.stop_s * 1e3,
                    kill.recovered,
                    kill.written
                ));
                figures
                    .violations
                    .extend(problems.into_iter().map(|p| format!("kill {i}: {p}")));
                figures.kills.push(kill);
            }
            Err(e) => figures.violations.push(format!("kill {i}: {e}")),
        }
        bar.inc(1);
    }
    bar.finish();
    figures
}

/// Steps and durable count from the killed run's log, and the log itself.
#[derive(Default)]
struct Progress {
    step: AtomicI64,
    durable: AtomicI64,
    log: Mutex<String>,
}

/// One rollout killed after `delay`; the kill's figures and the violations it showed, or why
/// it could not be measured (a violation too).
fn kill_once(
    emu: &Emulator,
    ws: &Workspace,
    script: &Path,
    policy: Option<&Path>,
    delay: Duration,
) -> Result<(Kill, Vec<String>), String> {
    let before = ws.episode_files();
    let mut cmd = Command::new(sadp_tui());
    cmd.arg("--store")
        .arg(ws.data())
        .args(["--headless", "--robot", "ur5e", "--script"])
        .arg(script)
        .current_dir(workspace_root())
        .env("RUST_LOG", LOG)
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
    match policy {
        Some(p) => cmd.arg("--policy").arg(p),
        None => cmd.arg("--no-policy"),
    };
    let mut tui = Killed(emu.with_env(cmd).spawn().map_err(|e| e.to_string())?);
    let progress = Arc::new(Progress {
        step: AtomicI64::new(-1),
        durable: AtomicI64::new(0),
        log: Mutex::default(),
    });
    let stderr = tui.0.stderr.take().ok_or("no stderr")?;
    let reader = {
        let progress = progress.clone();
        std::thread::spawn(move || read_log(stderr, &progress))
    };
    let log = || progress.log.lock().map(|l| l.clone()).unwrap_or_default();

    // The rollout is recording: wait for its first step, then a random while.
    let deadline = Instant::now() + Duration::from_secs(180);
    while progress.step.load(Ordering::SeqCst) < 0 {
        if Instant::now() > deadline || reader.is_finished() {
            return Err(format!("no recorded step; sadp-tui said:\n{}", log()));
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    std::thread::sleep(delay);
    let mut control = emu.control();
    let pre = control.status();
    if !pre.program_running || tui.0.try_wait().ok().flatten().is_some() {
        return Err(format!(
            "the rollout was not running at the kill ({}); sadp-tui said:\n{}",
            pre.raw,
            log()
        ));
    }
    tui.0.kill().map_err(|e| e.to_string())?; // SIGKILL
    let killed_at = Instant::now();
    let (settled, last) = control.wait_settled(pre.time, 2.0);
    let wall = killed_at.elapsed();
    let _ = tui.0.wait();
    // The pipe ends with the process; a reader still blocked after 5 s (a leftover child
    // holding it) is abandoned with what it has read.
    let waited = Instant::now() + Duration::from_secs(5);
    while !reader.is_finished() && Instant::now() < waited {
        std::thread::sleep(Duration::from_millis(10));
    }
    let written = u32::try_from(progress.step.load(Ordering::SeqCst) + 1).unwrap_or(0);
    let durable = u32::try_from(progress.durable.load(Ordering::SeqCst)).unwrap_or(0);

    let mut problems = Vec::new();
    let (Some(stopped), Some(at_rest)) = (settled.stopped, settled.at_rest) else {
        return Err(format!(
            "the emulator did not stop and rest within 2 s (wall {wall:?}): {settled:?}, {}",
            last.raw
        ));
    };
    let stop_s = stopped - pre.time;
    if stop_s > STOP_LIMIT_S {
        problems.push(format!(
            "program stopped {:.0} ms after the kill",
            stop_s * 1e3
        ));
    }
    if !last.last_stop.contains("watchdog") {
        problems.push(format!("stopped by {:?}, not the watchdog", last.last_stop));
    }

    // A restarted sadp-tui on the same data folder registers the file left behind.
    let restart = ws.run_script("restart", "screen episodes\nquit\n", &[]);
    assert_ok(&restart);
    let said = String::from_utf8_lossy(&restart.stderr);
    if !said.contains("registered 1 episode file(s) left by an earlier session") {
        problems.push(format!("the restart did not register the file: {said}"));
    }
    let new: Vec<PathBuf> = ws
        .episode_files()
        .into_iter()
        .filter(|f| !before.contains(f))
        .collect();
    let [file] = new.as_slice() else {
        return Err(format!("{} new episode files: {new:?}", new.len()));
    };
    let reader = EpisodeReader::recover(file).map_err(|e| format!("recover: {e}"))?;
    let recovered = reader.n_frames() as u32;
    let steps = reader.read_steps().map_err(|e| format!("read: {e}"))?;
    if steps.len() as u32 != recovered
        || steps
            .iter()
            .enumerate()
            .any(|(i, s)| s.frame.step != i as u32)
    {
        problems.push(format!(
            "{recovered} frames recovered but the steps read differ"
        ));
    }
    if recovered < durable {
        problems.push(format!(
            "{recovered} frames recovered, {durable} were durable"
        ));
    }
    // The kill may fall between a step's write and its log line: one more than logged.
    if recovered > written + 1 {
        problems.push(format!("{recovered} frames recovered, {written} recorded"));
    }
    let store = Store::open(&ws.data()).map_err(|e| e.to_string())?;
    let record = store
        .episodes()
        .map_err(|e| e.to_string())?
        .into_iter()
        .find(|e| e.path.file_name() == file.file_name());
    match record {
        Some(r) if r.status == EpisodeStatus::Interrupted && r.n_frames == recovered => {}
        other => problems.push(format!("the store lists {other:?} for {}", file.display())),
    }
    let kill = Kill {
        stop_s,
        rest_s: at_rest - pre.time,
        written,
        durable,
        recovered,
    };
    Ok((kill, problems))
}

/// Follows the killed run's log: `… step recorded step=N durable=D`.
fn read_log(stderr: std::process::ChildStderr, progress: &Progress) {
    for line in BufReader::new(stderr).lines() {
        let Ok(line) = line else { break };
        if let Some(at) = line.find("step recorded ") {
            let field = |name: &str| {
                line[at..]
                    .split(' ')
                    .find_map(|w| w.strip_prefix(name))
                    .and_then(|v| v.parse::<i64>().ok())
            };
            if let (Some(step), Some(durable)) = (field("step="), field("durable=")) {
                progress.step.store(step, Ordering::SeqCst);
                progress.durable.store(durable, Ordering::SeqCst);
            }
            continue;
        }
        if let Ok(mut log) = progress.log.lock() {
            log.push_str(&line);
            log.push('\n');
        }
    }
}
