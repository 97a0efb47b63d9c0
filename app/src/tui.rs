//! The interactive terminal: `ratatui::init` (raw mode, alternate screen, a panic hook that
//! restores the terminal) and `ratatui::restore`, a frame every 33 ms, keys through the keymap,
//! worker reports drained each frame.

use std::sync::mpsc::Receiver;
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use crossterm::event::{self, Event, KeyCode, KeyEventKind};
use ratatui::DefaultTerminal;
use sadp_panes::status::Level;

use crate::action::Action;
use crate::keymap::Key;
use crate::report::Report;
use crate::state::AppState;

const FRAME: Duration = Duration::from_millis(33);
/// Teleop with a held stick steps at the control rate.
const TELEOP_PERIOD: Duration = Duration::from_millis(100);

/// Leaves raw mode and the alternate screen (also before an exit on a second signal).
pub(crate) fn restore() {
    ratatui::restore();
}

/// Runs the interactive loop until `quit`.
pub(crate) fn run(app: &mut AppState, reports: &Receiver<Report>) -> Result<()> {
    let mut terminal = ratatui::try_init()
        .context("opening the terminal (raw mode, alternate screen: is this a terminal?)")?;
    tracing::info!("TUI started");
    let result = event_loop(app, reports, &mut terminal);
    ratatui::restore();
    if let Err(e) = &result {
        tracing::error!("TUI stopped: {e:#}");
    }
    result
}

fn event_loop(
    app: &mut AppState,
    reports: &Receiver<Report>,
    terminal: &mut DefaultTerminal,
) -> Result<()> {
    let mut last_teleop = Instant::now();
    let mut logged = 0;
    if let Ok(size) = terminal.size() {
        dispatch(app, Action::Resize(size.width, size.height));
    }
    while !app.quit {
        terminal
            .draw(|f| crate::view::draw(app, f.area(), f.buffer_mut()))
            .context("drawing the screen")?;
        let deadline = Instant::now() + FRAME;
        // Keys first, so input is handled within one frame whatever the workers do.
        while event::poll(deadline.saturating_duration_since(Instant::now()))? {
            let key = match event::read()? {
                Event::Key(key) => key,
                Event::Resize(w, h) => {
                    dispatch(app, Action::Resize(w, h));
                    continue;
                }
                _ => continue,
            };
            if key.kind != KeyEventKind::Release {
                let action = match app.keymap.lookup(app.mode(), Key::from_event(&key)) {
                    Some(a) => Some(a),
                    None if app.mode() == "text" => match key.code {
                        KeyCode::Char(c) => Some(Action::InputChar(c)),
                        _ => None,
                    },
                    None => None,
                };
                if let Some(a) = action {
                    dispatch(app, a);
                }
            }
            if app.quit {
                return Ok(());
            }
        }
        while let Ok(report) = reports.try_recv() {
            app.report(report)?;
        }
        log_status(app, &mut logged);
        let stick_held = app.stick_twist.iter().any(|v| *v != 0.0);
        if app.ui.screen == sadp_panes::Screen::Teleop
            && app.ui.teleop.recording
            && stick_held
            && app.pending == 0
            && last_teleop.elapsed() >= TELEOP_PERIOD
        {
            last_teleop = Instant::now();
            dispatch(app, Action::TeleopStep(1));
        }
    }
    Ok(())
}

/// Writes each new message of the event log to the log (the TUI's log file), once.
fn log_status(app: &AppState, logged: &mut u64) {
    for entry in app.ui.log.since(*logged) {
        let text = &entry.text;
        match entry.level {
            Level::Info => tracing::info!("{text}"),
            Level::Warn => tracing::warn!("{text}"),
            Level::Error => tracing::error!("{text}"),
        }
    }
    *logged = app.ui.log.last_seq();
}

fn dispatch(app: &mut AppState, action: Action) {
    let mut next = Some(action);
    while let Some(a) = next {
        next = match app.update(a) {
            Ok(n) => n,
            Err(e) => {
                app.error(format!("{e:#}"));
                None
            }
        };
    }
}
