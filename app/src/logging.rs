//! Logs: `tracing` with an `EnvFilter` (`RUST_LOG`, default `warn,sadp_tui=info`) and the `log`
//! bridge, so the messages of ort, mcap, rapier and gilrs arrive too. Subcommands and headless
//! runs log to stderr; the interactive TUI owns the terminal, so it logs to
//! `<data folder>/logs/sadp-tui.log` (appended) instead. User-facing one-line errors are not
//! logs: they are printed as they are.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use tracing_subscriber::EnvFilter;
use tracing_subscriber::util::SubscriberInitExt;

/// The filter when `RUST_LOG` is unset (or empty).
pub(crate) const DEFAULT_FILTER: &str = "warn,sadp_tui=info";

/// Where log lines go.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum Sink {
    Stderr,
    /// Appended to this file (its folder is created).
    File(PathBuf),
}

/// The TUI's log file in the data folder `data_dir`.
pub(crate) fn tui_log_file(data_dir: &Path) -> PathBuf {
    data_dir.join("logs").join("sadp-tui.log")
}

/// The filter from `RUST_LOG`; a malformed one is a one-line error naming it.
fn filter(var: Option<String>) -> Result<EnvFilter> {
    match var.filter(|v| !v.trim().is_empty()) {
        None => Ok(EnvFilter::new(DEFAULT_FILTER)),
        Some(text) => EnvFilter::try_new(&text).with_context(|| format!("RUST_LOG={text:?}")),
    }
}

/// Installs the process's subscriber (and the `log` bridge) writing to `sink`.
pub(crate) fn init(sink: &Sink) -> Result<()> {
    let filter = filter(std::env::var("RUST_LOG").ok())?;
    let builder = tracing_subscriber::fmt().with_env_filter(filter);
    let installed = match sink {
        Sink::Stderr => builder
            .with_writer(std::io::stderr)
            .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
            .without_time()
            .with_target(true)
            .finish()
            .try_init(),
        Sink::File(path) => {
            if let Some(dir) = path.parent() {
                std::fs::create_dir_all(dir)
                    .with_context(|| format!("creating the log folder {}", dir.display()))?;
            }
            let file = std::fs::OpenOptions::new()
                .create(true)
                .append(true)
                .open(path)
                .with_context(|| format!("opening the log file {}", path.display()))?;
            builder
                .with_writer(std::sync::Mutex::new(file))
                .with_ansi(false)
                .finish()
                .try_init()
        }
    };
    // A second init (tests) keeps the first subscriber.
    let _ = installed;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rust_log_is_read_and_a_bad_one_names_itself() {
        let default = EnvFilter::new(DEFAULT_FILTER).to_string();
        assert_eq!(
            filter(None).map(|f| f.to_string()).ok(),
            Some(default.clone())
        );
        assert_eq!(
            filter(Some("  ".into())).map(|f| f.to_string()).ok(),
            Some(default)
        );
        assert_eq!(
            filter(Some("debug".into())).map(|f| f.to_string()).ok(),
            Some("debug".into())
        );
        let err = format!("{:#}", filter(Some("sadp=loud".into())).unwrap_err());
        assert!(err.contains("RUST_LOG=\"sadp=loud\""), "{err}");
    }

    #[test]
    fn the_tui_logs_into_the_data_folder() {
        assert_eq!(
            tui_log_file(Path::new("/d")),
            PathBuf::from("/d/logs/sadp-tui.log")
        );
    }
}
