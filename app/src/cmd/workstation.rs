//! `sadp-tui` with no subcommand: the interactive TUI, or a headless script with `--headless`.
//! Both build the same app (robot, planner, policy, store workers) and run the same `update`.

use std::sync::Arc;
use std::sync::mpsc;
use std::time::Duration;

use anyhow::{Context, Result, bail};

use sadp_core::{SteppedClock, SystemClock};
use sadp_robot::StopHandle;

use sadp_panes::rollout::PolicyLine;

use crate::action::Action;
use crate::config::GlobalArgs;
use crate::keymap::Keymap;
use crate::report::{Event, Report};
use crate::rerun_log::{RerunLog, RerunSink};
use crate::rollout::{Rollout, Ticker};
use crate::state::{AppState, Settings, Workers};
use crate::workers::robot::{self as robot_worker, RobotCmd};

pub(crate) fn run(global: &GlobalArgs) -> Result<()> {
    // The workstation records, registers and recovers episode files: one per data folder. Taken
    // before anything is read, so a refused second one has done nothing.
    let _lock = crate::cmd::lock_data_folder(
        global,
        if global.headless {
            "a headless script"
        } else {
            "the TUI"
        },
    )?;
    let script = match (&global.headless, &global.script) {
        (true, Some(path)) => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("reading script {}", path.display()))?;
            Some(
                crate::script::parse(&text)
                    .with_context(|| format!("script {}", path.display()))?,
            )
        }
        (true, None) => bail!("--headless needs --script FILE"),
        _ => None,
    };
    let headless = script.is_some();
    let (mut app, reports, threads) = build(global, headless)?;
    if headless {
        // Snapshots are drawn at this size (the TUI reports its terminal's).
        let (w, h) = crate::view::SNAPSHOT_SIZE;
        app.update(Action::Resize(w, h))?;
    }
    watch_signals(
        app.workers.stop.clone(),
        app.workers.reports.clone(),
        headless,
    )?;
    // Closing the workers' channels makes them close any open recording; wait for that, so
    // nothing recorded is lost when the process exits.
    let shut_down = |app: AppState| {
        drop(app);
        for t in threads {
            let _ = t.join();
        }
    };
    match script {
        Some(lines) => {
            let result =
                crate::headless::run(&mut app, &reports, &lines, global.snapshots.as_deref());
            let signal = app.exit_on_idle.clone();
            shut_down(app);
            let outcome = result?;
            if let Some(name) = signal {
                bail!("{}", signal_exit(&name, &outcome.errors));
            }
            if !outcome.errors.is_empty() {
                bail!(
                    "script ran {} lines with {} error(s); first: {}",
                    outcome.lines,
                    outcome.errors.len(),
                    outcome.errors[0]
                );
            }
            println!("script ok: {} lines", outcome.lines);
            Ok(())
        }
        None => {
            let result = crate::tui::run(&mut app, &reports);
            let signal = app.exit_on_idle.clone();
            shut_down(app);
            result?;
            if let Some(name) = signal {
                bail!("{}", signal_exit(&name, &[]));
            }
            Ok(())
        }
    }
}

/// How long an exit on a signal may take (stopping, closing and registering the episode) before
/// the process exits anyway.
const SIGNAL_GRACE: Duration = Duration::from_secs(10);

/// The one line a run ended by a signal exits with (non-zero).
fn signal_exit(name: &str, errors: &[String]) -> String {
    match errors.first() {
        None => format!("{name}: the arm was stopped and the open episode saved; exiting"),
        Some(first) => format!(
            "{name}: exiting after {} error(s); first: {first}",
            errors.len()
        ),
    }
}

/// SIGINT, SIGTERM and SIGHUP: the first stops the arm at once (the stop handle, from this
/// thread: it waits for nobody) and asks the app to close and register the open episode and
/// exit; a second one, or [`SIGNAL_GRACE`] without an exit, ends the process at once.
fn watch_signals(
    stop: Option<Arc<dyn StopHandle>>,
    reports: mpsc::Sender<Report>,
    headless: bool,
) -> Result<()> {
    use signal_hook::consts::{SIGHUP, SIGINT, SIGTERM};
    let mut signals = signal_hook::iterator::Signals::new([SIGINT, SIGTERM, SIGHUP])
        .context("installing the SIGINT / SIGTERM / SIGHUP handlers")?;
    let exit_now = move |name: &str, sig: i32, why: &str| {
        if !headless {
            crate::tui::restore();
        }
        eprintln!("sadp-tui: {name}: {why}; exiting now");
        std::process::exit(128 + sig);
    };
    std::thread::Builder::new()
        .name("sadp-signals".into())
        .spawn(move || {
            let mut first = true;
            for sig in signals.forever() {
                let name = match sig {
                    SIGINT => "SIGINT",
                    SIGTERM => "SIGTERM",
                    _ => "SIGHUP",
                };
                let stopped = stop.as_ref().map(|h| h.stop());
                if !first {
                    exit_now(name, sig, "second signal");
                }
                first = false;
                if let Some(Err(e)) = &stopped {
                    eprintln!("sadp-tui: {name}: {e}");
                }
                if reports
                    .send(Report::progress(Event::Signal(name.into())))
                    .is_err()
                {
                    exit_now(name, sig, "the app is gone");
                }
                std::thread::spawn(move || {
                    std::thread::sleep(SIGNAL_GRACE);
                    exit_now(name, sig, "the workers did not finish in time");
                });
            }
        })
        .context("starting the signal thread")?;
    Ok(())
}

/// Builds the app and starts its workers. Nothing here blocks on a model: the policy loads in
/// the robot worker after the first screen is up.
type Built = (
    AppState,
    mpsc::Receiver<Report>,
    Vec<std::thread::JoinHandle<()>>,
);

fn build(global: &GlobalArgs, headless: bool) -> Result<Built> {
    let data_dir = global.data_dir();
    let keymap = Keymap::load(global.keymap.as_deref())?;
    let (report_tx, report_rx) = mpsc::channel();
    let ticker = if headless {
        Ticker::Stepped {
            clock: Arc::new(SteppedClock::new(0.0)),
            dt: robot_worker::DT,
        }
    } else {
        Ticker::Wall(Arc::new(SystemClock::new()))
    };
    let (rerun, rerun_note) = match RerunLog::open(&global.rerun) {
        Ok(r) => (r, None),
        // A file the operator named is written or the start fails, never silently skipped.
        Err(e) if matches!(global.rerun, RerunSink::Save(_)) => return Err(e),
        Err(e) => (RerunLog::off(), Some(format!("Rerun off: {e:#}"))),
    };
    let (backend, robot_note) = crate::robots::open(global.robot);
    // Taken before the robot moves to its worker: the UI thread stops the arm through it.
    let stop = backend.robot.stop_handle();
    let rollout = Rollout::new(backend.robot, ticker, rerun).with_perception(backend.perception);
    let (robot_tx, robot_rx) = mpsc::channel();
    let tx = report_tx.clone();
    let robot_thread = std::thread::Builder::new()
        .name("sadp-robot".into())
        .spawn(move || robot_worker::run(rollout, robot_rx, tx))
        .context("starting the robot worker")?;
    let (io_tx, io_rx) = mpsc::channel();
    let tx = report_tx.clone();
    let dir = data_dir.clone();
    let io_thread = std::thread::Builder::new()
        .name("sadp-io".into())
        .spawn(move || crate::workers::io::run(dir, io_rx, tx))
        .context("starting the store worker")?;
    let planner = crate::planners::build(global.planner, None)
        .with_context(|| format!("--planner {}", global.planner.name()))?;
    let settings = Settings {
        data_dir,
        policy: global.policy_source(),
        seed: global.seed,
        paced: !headless,
        max_steps: global.max_steps,
    };
    let workers = Workers {
        robot: robot_tx,
        io: io_tx,
        planner,
        reports: report_tx.clone(),
        stop,
    };
    let mut app = AppState::new(keymap, workers, settings);
    app.ui.rollout.robot = global.robot.name().to_owned();
    // An explicit --policy loads now (a bundle that cannot load is an error before anything
    // runs); otherwise the bundle is chosen per task once one is planned.
    match app.settings.policy.as_ref().map(|s| s.explicit.clone()) {
        Some(Some(dir)) => app.robot(RobotCmd::LoadPolicy(dir)),
        Some(None) => {
            app.ui.rollout.policy = PolicyLine::Missing(
                "the bundle of the task loads once a task is planned (i, p)".into(),
            );
        }
        None => {
            app.ui.rollout.policy =
                PolicyLine::Missing("--no-policy: steps are scripted holds".into());
        }
    }
    // Files left by a session that was killed get registered (as interrupted) before anything
    // new is recorded.
    app.io(crate::workers::io::IoCmd::RecoverUnlisted);
    let _ = app.update(Action::RefreshEpisodes)?;
    if !headless {
        crate::workers::gamepad::start(report_tx);
    }
    if let Some(note) = robot_note {
        app.error(note);
    } else if let Some(note) = rerun_note {
        app.warn(note);
    } else {
        app.info("type a task (i), plan it (p), review and accept (a); tab switches screens");
    }
    Ok((app, report_rx, vec![robot_thread, io_thread]))
}
