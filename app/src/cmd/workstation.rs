//! `sadp-tui` with no subcommand: the interactive TUI, or a headless script with `--headless`.
//! Both build the same app (robot, planner, policy, store workers) and run the same `update`.

use std::sync::Arc;
use std::sync::mpsc;

use anyhow::{Context, Result, bail};

use sadp_core::{SteppedClock, SystemClock};

use crate::action::Action;
use crate::config::GlobalArgs;
use crate::keymap::Keymap;
use crate::report::Report;
use crate::rerun_log::RerunLog;
use crate::rollout::{Rollout, Ticker};
use crate::state::{AppState, Settings, Workers};
use crate::workers::robot::{self as robot_worker, RobotCmd};

pub(crate) fn run(global: &GlobalArgs) -> Result<()> {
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
            shut_down(app);
            let outcome = result?;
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
            shut_down(app);
            result
        }
    }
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
        policy_dir: global.policy_dir(),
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
    app.robot(RobotCmd::LoadPolicy(app.settings.policy_dir.clone()));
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
