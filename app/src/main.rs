//! `sadp-tui`: the SADP operator workstation.
//!
//! With no subcommand it opens the TUI (or runs a headless script); the subcommands generate
//! demonstrations, evaluate policies, compute continuation metrics, export training sets and train.

mod action;
mod cmd;
mod config;
mod headless;
mod keymap;
mod kinematic_robot;
mod labels;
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

use clap::{Parser, Subcommand};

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
    /// Bulk review: accept unreviewed labelled episodes and queue accepted ones for export.
    Review(cmd::review::ReviewArgs),
    /// Train a policy bundle on an exported training set with sadp-train and register it.
    Train(cmd::train::TrainArgs),
    /// Eye-to-hand camera calibration: the arm shows a chessboard, Tsai–Lenz solves, the
    /// extrinsic is saved (paper §IV-A1).
    Calibrate(cmd::calibrate::CalibrateArgs),
}

fn main() {
    let cli = Cli::parse();
    let result = match cli.command {
        Some(Command::Generate(args)) => cmd::generate::run(&cli.global, args),
        Some(Command::Eval(args)) => cmd::eval::run(&cli.global, args),
        Some(Command::Metrics(args)) => cmd::metrics::run(&cli.global, args),
        Some(Command::Export(args)) => cmd::export::run(&cli.global, args),
        Some(Command::Train(args)) => cmd::train::run(&cli.global, args),
        Some(Command::Review(args)) => cmd::review::run(&cli.global, args),
        Some(Command::Calibrate(args)) => cmd::calibrate::run(&cli.global, args),
        None => cmd::workstation::run(&cli.global),
    };
    if let Err(err) = result {
        // One clear line (with its causes) and a non-zero exit.
        eprintln!("sadp-tui: {err:#}");
        std::process::exit(1);
    }
}
