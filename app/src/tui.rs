//! The interactive terminal: crossterm raw mode + alternate screen, a frame every 33 ms, keys
//! through the keymap, worker reports drained each frame. A panic hook restores the terminal.

use std::io::Stdout;
use std::sync::mpsc::Receiver;
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use crossterm::event::{self, Event, KeyCode, KeyEventKind};
use crossterm::execute;
use crossterm::terminal::{
    EnterAlternateScreen, LeaveAlternateScreen, disable_raw_mode, enable_raw_mode,
};
use ratatui::Terminal;
use ratatui::backend::CrosstermBackend;

use crate::action::Action;
use crate::keymap::Key;
use crate::report::Report;
use crate::state::AppState;

const FRAME: Duration = Duration::from_millis(33);
/// Teleop with a held stick steps at the control rate.
const TELEOP_PERIOD: Duration = Duration::from_millis(100);

/// Leaves raw mode and the alternate screen (also before an exit on a second signal).
pub(crate) fn restore() {
    let _ = disable_raw_mode();
    let _ = execute!(
        std::io::stdout(),
        LeaveAlternateScreen,
        crossterm::cursor::Show
    );
}

/// Installs a panic hook that restores the terminal before printing the panic.
fn install_panic_hook() {
    let previous = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        restore();
        previous(info);
    }));
}

/// Runs the interactive loop until `quit`.
pub(crate) fn run(app: &mut AppState, reports: &Receiver<Report>) -> Result<()> {
    install_panic_hook();
    enable_raw_mode().context("switching the terminal to raw mode (is this a terminal?)")?;
    execute!(std::io::stdout(), EnterAlternateScreen).context("entering the alternate screen")?;
    let mut terminal =
        Terminal::new(CrosstermBackend::new(std::io::stdout())).context("opening the terminal")?;
    let result = event_loop(app, reports, &mut terminal);
    restore();
    result
}

fn event_loop(
    app: &mut AppState,
    reports: &Receiver<Report>,
    terminal: &mut Terminal<CrosstermBackend<Stdout>>,
) -> Result<()> {
    let mut last_teleop = Instant::now();
    while !app.quit {
        terminal
            .draw(|f| crate::view::draw(app, f.area(), f.buffer_mut()))
            .context("drawing the screen")?;
        let deadline = Instant::now() + FRAME;
        // Keys first, so input is handled within one frame whatever the workers do.
        while event::poll(deadline.saturating_duration_since(Instant::now()))? {
            if let Event::Key(key) = event::read()?
                && key.kind != KeyEventKind::Release
            {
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
