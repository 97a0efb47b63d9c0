//! `sadp-tui`: the SADP operator workstation.
//!
//! With no subcommand it opens the TUI (or runs a headless script); the subcommands generate
//! demonstrations, evaluate policies, compute continuation metrics, export training sets and train.

mod action;
mod assets;
mod cmd;
mod config;
mod headless;
mod keymap;
mod kinematic_robot;
mod labels;
mod logging;
mod plan_edit;
mod planners;
mod policy_choice;
mod policy_runner;
mod recorder;
mod report;
mod rerun_log;
mod robots;
mod rollout;
mod rows;
mod script;
mod state;
mod teleop;
mod time;
mod tui;
mod update;
mod view;
mod wiring;
mod workers;

use clap::{CommandFactory, FromArgMatches, Parser, Subcommand};

/// The SADP operator workstation: plan, run, record, annotate and retrain subgoal-aware policies.
#[derive(Debug, Parser)]
#[command(name = "sadp-tui", version, about)]
struct Cli {
    #[command(flatten)]
    global: config::GlobalArgs,
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Generate scripted, labelled demonstrations in the simulator (paper §III-A).
    Generate(cmd::generate::GenerateArgs),
    /// Roll out a policy bundle and print success rates (paper Table I).
    Eval(cmd::eval::EvalArgs),
    /// Continuation metrics and the tau sweep on recorded episodes (paper Table III, Fig. 3).
    Metrics(cmd::metrics::MetricsArgs),
    /// Export the retraining queue as a training set (safetensors + manifest).
    Export(cmd::export::ExportArgs),
    /// Import episodes recorded elsewhere into the store (a LeRobot v3.0 dataset), ready to
    /// annotate.
    Import(cmd::lerobot::ImportArgs),
    /// Bulk review: accept unreviewed labelled episodes and queue accepted ones for export.
    Review(cmd::review::ReviewArgs),
    /// Train a policy bundle on an exported training set with sadp-train and register it.
    Train(cmd::train::TrainArgs),
    /// Eye-to-hand camera calibration: the arm shows a chessboard, Tsai–Lenz solves, the
    /// extrinsic is saved (paper §IV-A1).
    Calibrate(cmd::calibrate::CalibrateArgs),
    /// Install the shipped assets (policies/, models/text-encoder, a link to the checkout's
    /// .venv) into the data folder, where an installed sadp-tui finds them.
    Setup(cmd::setup::SetupArgs),
}

/// The command line, with the environment table under `--help`.
fn parse_cli() -> Cli {
    let command = Cli::command().after_help(wiring::environment_help());
    let matches = command.get_matches();
    Cli::from_arg_matches(&matches).unwrap_or_else(|e| e.exit())
}

fn main() {
    let cli = parse_cli();
    // The TUI owns the terminal: its logs go to a file. Everything else logs to stderr.
    let interactive = cli.command.is_none() && !cli.global.headless;
    let sink = if interactive {
        logging::Sink::File(logging::tui_log_file(&cli.global.data_dir()))
    } else {
        logging::Sink::Stderr
    };
    if let Err(err) = logging::init(&sink) {
        eprintln!("sadp-tui: {err:#}");
        std::process::exit(2);
    }
    let assets = cli.global.assets();
    tracing::debug!(
        "sadp-tui {}: asset roots {}",
        env!("CARGO_PKG_VERSION"),
        assets.searched()
    );
    assets::init(assets);
    let result = match cli.command {
        Some(Command::Generate(args)) => cmd::generate::run(&cli.global, args),
        Some(Command::Eval(args)) => cmd::eval::run(&cli.global, args),
        Some(Command::Metrics(args)) => cmd::metrics::run(&cli.global, args),
        Some(Command::Export(args)) => cmd::export::run(&cli.global, args),
        Some(Command::Import(args)) => cmd::lerobot::run_import(&cli.global, args),
        Some(Command::Train(args)) => cmd::train::run(&cli.global, args),
        Some(Command::Review(args)) => cmd::review::run(&cli.global, args),
        Some(Command::Calibrate(args)) => cmd::calibrate::run(&cli.global, args),
        Some(Command::Setup(args)) => cmd::setup::run(&cli.global, args),
        None => cmd::workstation::run(&cli.global),
    };
    if let Err(err) = result {
        // One clear line (with its causes) and a non-zero exit.
        eprintln!("sadp-tui: {err:#}");
        std::process::exit(1);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every `SADP_*` variable named in the sources of the app and the crates it wires is in
    /// `--help`: as an option's `[env: …]` or in the environment table.
    #[test]
    fn help_lists_every_environment_variable() {
        let help = Cli::command()
            .after_help(wiring::environment_help())
            .render_long_help()
            .to_string();
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
        let mut missing = Vec::new();
        for dir in [
            "app/src",
            "robot",
            "planner/src",
            "policy/src",
            "annotate/src",
        ] {
            for var in variables_in(&root.join(dir)) {
                if !help.contains(&var) && !missing.contains(&var) {
                    missing.push(var);
                }
            }
        }
        assert!(missing.is_empty(), "not in --help: {missing:?}\n{help}");
        for var in [
            "ORT_DYLIB_PATH",
            "OPENAI_API_KEY",
            "RUST_LOG",
            "SADP_STORE",
            "SADP_ASSETS",
        ] {
            assert!(help.contains(var), "{var} not in --help");
        }
    }

    /// The `"SADP_…"` string literals of the non-test Rust files under `dir`.
    fn variables_in(dir: &std::path::Path) -> Vec<String> {
        let mut found = Vec::new();
        let mut stack = vec![dir.to_path_buf()];
        while let Some(d) = stack.pop() {
            for e in std::fs::read_dir(&d).into_iter().flatten().flatten() {
                let p = e.path();
                let name = p.file_name().map(|n| n.to_string_lossy().into_owned());
                let name = name.unwrap_or_default();
                if p.is_dir() {
                    if !matches!(
                        name.as_str(),
                        "tests" | "benches" | "target" | "sidecar" | "bin"
                    ) {
                        stack.push(p);
                    }
                    continue;
                }
                if !name.ends_with(".rs") || name == "tests.rs" {
                    continue;
                }
                let text = std::fs::read_to_string(&p).unwrap_or_default();
                // Only the part before the unit tests.
                let text = text.split("#[cfg(test)]").next().unwrap_or_default();
                for piece in text.split("\"SADP_").skip(1) {
                    let var: String = piece
                        .chars()
                        .take_while(|c| c.is_ascii_uppercase() || c.is_ascii_digit() || *c == '_')
                        .collect();
                    if piece[var.len()..].starts_with('"') && !var.is_empty() {
                        found.push(format!("SADP_{var}"));
                    }
                }
            }
        }
        found
    }
}
