//! Headless mode (DESIGN.md §4.8): a script of actions runs through the same `update` as the
//! keyboard, on a stepped clock. After each line the runner waits until every command sent to a
//! worker has been answered (a blocking receive, never a sleep), so a script is deterministic.

use std::path::Path;
use std::sync::mpsc::{Receiver, RecvTimeoutError};
use std::time::Duration;

use anyhow::{Context, Result, bail};

use sadp_panes::status::Level;

use crate::report::Report;
use crate::script::ScriptLine;
use crate::state::AppState;
use crate::view::{SNAPSHOT_SIZE, screen_text};

/// How long a single worker command may take before the script fails (a policy step is tens
/// of milliseconds; training jobs report progress well within this).
const WORKER_TIMEOUT: Duration = Duration::from_secs(600);

/// What a script run produced.
#[derive(Debug, Default)]
pub(crate) struct Outcome {
    pub(crate) lines: usize,
    pub(crate) errors: Vec<String>,
    seen: u64,
}

/// Runs `script` to its end (or `quit`); errors shown in the status line are collected.
pub(crate) fn run(
    app: &mut AppState,
    reports: &Receiver<Report>,
    script: &[ScriptLine],
    snapshots: Option<&Path>,
) -> Result<Outcome> {
    let mut outcome = Outcome::default();
    if let Some(dir) = snapshots {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    // Start-up work (policy loading, the first episode list) settles before line 1.
    settle(app, reports, &mut outcome, 0)?;
    for line in script {
        outcome.lines += 1;
        let mut next = Some(line.action.clone());
        while let Some(a) = next {
            next = app
                .update(a)
                .with_context(|| format!("line {}: {}", line.line, line.text))?;
        }
        check_status(app, &mut outcome, line.line);
        settle(app, reports, &mut outcome, line.line)?;
        if let Some(name) = app.snapshot.take() {
            let text = screen_text(app, SNAPSHOT_SIZE);
            match snapshots {
                Some(dir) => {
                    let path = dir.join(format!("{}.txt", sanitize(&name)));
                    std::fs::write(&path, text)
                        .with_context(|| format!("writing snapshot {}", path.display()))?;
                }
                None => println!("── snapshot {name} ──\n{text}"),
            }
        }
        if app.quit {
            break;
        }
    }
    Ok(outcome)
}

/// Waits for every outstanding worker command (and takes any report already there: a signal
/// arrives as one).
fn settle(
    app: &mut AppState,
    reports: &Receiver<Report>,
    outcome: &mut Outcome,
    line: usize,
) -> Result<()> {
    while let Ok(report) = reports.try_recv() {
        app.report(report)?;
        check_status(app, outcome, line);
    }
    while app.pending > 0 {
        let report = match reports.recv_timeout(WORKER_TIMEOUT) {
            Ok(r) => r,
            Err(RecvTimeoutError::Timeout) => bail!(
                "line {line}: a worker did not answer within {} s",
                WORKER_TIMEOUT.as_secs()
            ),
            Err(RecvTimeoutError::Disconnected) => bail!("line {line}: the workers stopped"),
        };
        app.report(report)?;
        check_status(app, outcome, line);
    }
    Ok(())
}

/// Prints each new message of the event log to stderr and remembers the errors.
fn check_status(app: &mut AppState, outcome: &mut Outcome, line: usize) {
    for entry in app.ui.log.since(outcome.seen) {
        let tag = match entry.level {
            Level::Info => "info",
            Level::Warn => "warning",
            Level::Error => "error",
        };
        eprintln!("[line {line}] {tag}: {}", entry.text);
        if entry.level == Level::Error {
            outcome.errors.push(format!("line {line}: {}", entry.text));
        }
    }
    outcome.seen = app.ui.log.last_seq();
}

/// A file-name-safe form of `name` (snapshot and report files).
pub(crate) fn sanitize(name: &str) -> String {
    name.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect()
}
