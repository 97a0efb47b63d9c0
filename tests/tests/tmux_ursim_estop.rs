//! The TUI's interactive sequence against the real `sadp-ursim` (issue 17, item 4): the real
//! `sadp-tui --robot ur5e` (not `--headless`) in tmux with `SADP_UR_POINTS=ursim`, typed like an
//! operator: instruction, plan, accept, run the policy for some steps, `!`. All along a poller
//! asks the emulator's control port `status` every 50 ms. The emulator must always answer (the
//! issue saw it freeze under the TUI after a few policy steps: a lock-order inversion, now
//! fixed), the program must be stopped and the joints at rest within 150 ms of the key (the
//! emulator's time, from its last `status` before the key; a joint faster than 1.3 rad/s at the
//! key gets the controller's braking time at 10 rad/s² on top of the stop), and the TUI must say
//! the arm stopped.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use sadp_e2e::tmux::Tmux;
use sadp_e2e::ursim::{Control, Emulator, LATE_MS};
use sadp_e2e::{Workspace, sadp_tui, workspace_root};

/// Issue 17's bound from the e-stop key to the joints at rest (emulated time).
const STOP_LIMIT_S: f64 = 0.150;
/// The servo program's stop deceleration (rad/s², `stopj(10)`; the emulator's the same).
const STOP_DECEL: f64 = 10.0;
/// Policy steps run before the e-stop (the issue's freezes came after a few to ~20 steps).
const STEPS: u32 = 25;

/// What the poller saw: each answer's round trip, and the failures.
#[derive(Default)]
struct Polls {
    round_trips: Vec<Duration>,
    failures: Vec<String>,
    /// The longest time between two answers.
    worst_gap: Duration,
}

/// The step counter on the rollout pane (`step N/M`).
fn step_of(screen: &str) -> Option<u32> {
    screen.match_indices("step ").find_map(|(at, _)| {
        let rest = &screen[at + 5..];
        rest[..rest.find('/')?].parse().ok()
    })
}

#[test]
fn estop_in_the_interactive_tui_stops_ursim_within_150_ms_and_the_emulator_always_answers() {
    let emu = Emulator::start(45_000);
    let ws = Workspace::new();
    let policy = workspace_root().join("policies").join("put_rubbish_in_bin");
    let policy_arg = if policy.join("policy.json").is_file() {
        format!("--policy {}", policy.display())
    } else {
        eprintln!("no shipped policy: scripted hold steps (the arm keeps its pose)");
        "--no-policy".to_owned()
    };
    // tmux runs the command with its server's environment: the emulator's variables go on the
    // command line.
    let cmd = format!(
        "env SADP_UR_HOST=127.0.0.1 SADP_UR_PORT_BASE={} SADP_UR_POINTS=ursim \
         SADP_UR_LATE_MS={LATE_MS} {} --robot ur5e --store {} {policy_arg} ; \
         echo sadp-tui-exited-$? ; sleep 30",
        emu.base,
        sadp_tui().display(),
        ws.data().display()
    );

    let stop = Arc::new(AtomicBool::new(false));
    let polls = Arc::new(Mutex::new(Polls::default()));
    let poller = {
        let (stop, polls, base) = (stop.clone(), polls.clone(), emu.base);
        std::thread::spawn(move || {
            let mut control = Control::connect(base);
            let mut last = Instant::now();
            while !stop.load(Ordering::SeqCst) {
                let asked = Instant::now();
                let answer = control.try_status();
                let now = Instant::now();
                let mut p = polls.lock().unwrap_or_else(|e| e.into_inner());
                match answer {
                    Ok(_) => {
                        p.round_trips.push(now - asked);
                        p.worst_gap = p.worst_gap.max(now - last);
                        last = now;
                    }
                    Err(e) => {
                        p.failures
                            .push(format!("no answer after {:?}: {e}", now - asked));
                        // A new connection, in case this one broke.
                        control = Control::connect(base);
                    }
                }
                drop(p);
                std::thread::sleep(Duration::from_millis(50));
            }
        })
    };

    let tmux = Tmux::start("ursim", &cmd);
    let limit = Duration::from_secs(120);
    tmux.plan_and_accept("put the rubbish in the bin", limit);
    tmux.keys(&["r"]);
    let running = tmux.wait_for("policy steps", limit, |s| {
        step_of(s).is_some_and(|n| n >= STEPS)
    });

    // The key, timed by the emulator's clock: its last answer before the key is the start.
    let mut control = emu.control();
    let earlier = control.status();
    std::thread::sleep(Duration::from_millis(6));
    let before = control.status();
    // The controller brakes at 10 rad/s² (`stopj(10)`): a joint faster than 1.3 rad/s at the key
    // cannot be at rest within 150 ms, however fast the stop arrives.
    let braking = before.joint_speed_since(&earlier) / STOP_DECEL;
    assert!(
        before.program_running,
        "the servo program runs: {}\n{running}",
        before.raw
    );
    tmux.keys(&["!"]);
    let (settled, last) = control.wait_settled(before.time, 2.0);
    let stopped = settled.stopped.map(|t| t - before.time);
    let at_rest = settled.at_rest.map(|t| t - before.time);
    eprintln!(
        "e-stop key to program stopped: {:?} ms, to joints at rest: {:?} ms (emulated); \
         braking time at the key's joint speed: {:.0} ms",
        stopped.map(|s| (s * 1e3).round()),
        at_rest.map(|s| (s * 1e3).round()),
        braking * 1e3
    );
    assert!(
        stopped.is_some_and(|s| s <= STOP_LIMIT_S),
        "program stopped {stopped:?} s after the key: {}",
        last.raw
    );
    let rest_limit = STOP_LIMIT_S.max(stopped.unwrap_or(0.0) + braking + 0.020);
    assert!(
        at_rest.is_some_and(|s| s <= rest_limit),
        "joints at rest {at_rest:?} s after the key (limit {rest_limit:.3} s): {}",
        last.raw
    );
    // Stopped by the TUI's stop (dashboard or the servo program's stop mode), not left to the
    // watchdog.
    assert!(
        last.last_stop != "-" && !last.last_stop.contains("watchdog"),
        "{}",
        last.raw
    );
    // The UI thread's confirmation (`arm stopped`), or the worker's when its interrupted call
    // returns (`robot stopped`); never `NOT confirmed`.
    let said = tmux.wait_for("the stop on screen", limit, |s| {
        s.contains("E-STOP: arm stopped") || s.contains("E-STOP: robot stopped")
    });
    assert!(!said.contains("NOT confirmed"), "{said}");

    tmux.keys(&["q"]);
    let exited = tmux.wait_for("exit", limit, |s| s.contains("sadp-tui-exited-"));
    assert!(exited.contains("sadp-tui-exited-0"), "{exited}");

    stop.store(true, Ordering::SeqCst);
    poller.join().expect("poller");
    let polls = polls.lock().unwrap_or_else(|e| e.into_inner());
    let worst = polls.round_trips.iter().max().copied().unwrap_or_default();
    eprintln!(
        "status poller: {} answers, worst round trip {worst:?}, worst gap {:?}",
        polls.round_trips.len(),
        polls.worst_gap
    );
    assert!(polls.failures.is_empty(), "{:?}", polls.failures);
    assert!(polls.round_trips.len() >= 20, "{}", polls.round_trips.len());
    // A frozen emulator never answers; one that answers within a second between two polls of
    // a loaded 2-core machine is alive.
    assert!(
        polls.worst_gap < Duration::from_secs(1),
        "{:?} without an answer",
        polls.worst_gap
    );
    // The episode the run recorded is closed and registered on quit.
    let files = ws.episode_files();
    assert_eq!(files.len(), 1, "{files:?}");
}
