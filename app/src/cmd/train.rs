//! `sadp-tui train`: runs `sadp-train fit` (the venv's Python trainer) on an exported training
//! set as a subprocess, streams its progress, registers the resulting bundle in the store and
//! has the store move the export's queue entries exported → training → trained (or failed, with
//! the reason): `Store::start_training`, `finish_training`, `fail_training`.
//!
//! A training set of one task warm-starts from that task's bundle (`super::warm_start`); the
//! registered bundle records the tasks it was trained on (provenance `tasks`), so the store can
//! tell which task a deployed bundle serves.

use std::path::{Path, PathBuf};
use std::process::Command;

use anyhow::{Context, Result, anyhow};
use sadp_sessions::{QueueEntryId, Store, StoreError};

use super::warm_start::{manifest_episodes, manifest_tasks, warm_start};
use crate::config::GlobalArgs;

/// Options of `sadp-tui train`.
#[derive(Debug, clap::Args)]
pub(crate) struct TrainArgs {
    /// Training-set folder written by `sadp-tui export` (dataset.safetensors + manifest.json).
    pub(crate) dataset: PathBuf,
    /// Policy variant: sadp, task_only, no_sg_action, sg_index, sg_action_only.
    #[arg(long, default_value = "sadp", value_parser = ["sadp", "task_only", "no_sg_action", "sg_index", "sg_action_only"])]
    pub(crate) variant: String,
    /// Training epochs [default: sadp-train's default].
    #[arg(long)]
    pub(crate) epochs: Option<u32>,
    /// Random seed (training is deterministic for a seed on CPU).
    #[arg(long, default_value_t = 0)]
    pub(crate) seed: u64,
    /// Bundle id in the store [default: <training-set folder>-<variant>-s<seed>].
    #[arg(long)]
    pub(crate) bundle_id: Option<String>,
    /// Run folder (checkpoints, loss curves, bundle/) [default: <data>/runs/<bundle id>].
    #[arg(long)]
    pub(crate) out: Option<PathBuf>,
    /// Continue an interrupted run from its checkpoint (entries may already be `training`).
    #[arg(long)]
    pub(crate) resume: bool,
    /// bf16 autocast in the trainer.
    #[arg(long)]
    pub(crate) bf16: bool,
    /// Data-parallel training processes (DDP on this machine, one thread each): 2 on a 2-core
    /// machine trains about twice as many steps per second as 1.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=64))]
    pub(crate) procs: u32,
    /// Train from random weights even when the task has a bundle to warm-start from.
    #[arg(long)]
    pub(crate) from_scratch: bool,
    /// The sadp-train executable [default: the assets' .venv/bin/sadp-train, else PATH].
    #[arg(long, env = "SADP_TRAIN")]
    pub(crate) sadp_train: Option<PathBuf>,
    /// Further arguments for `sadp-train fit` (after `--`, e.g. `-- --lambda-max 0.2 --tiny`).
    #[arg(last = true)]
    pub(crate) extra: Vec<String>,
}

pub(crate) fn run(global: &GlobalArgs, args: TrainArgs) -> Result<()> {
    let dataset = args
        .dataset
        .canonicalize()
        .with_context(|| format!("training set {}", args.dataset.display()))?;
    let entries = queue_entries(&dataset)?;
    let tasks = manifest_tasks(&dataset)?;
    let init = match init_skipped(&args).map_or_else(
        || warm_start(global.policy_source().as_ref(), &tasks, &args.variant),
        Err,
    ) {
        Ok(dir) => {
            tracing::info!("warm start from {}", dir.display());
            Some(dir)
        }
        Err(why) => {
            tracing::info!("training from scratch: {why}");
            None
        }
    };
    let bundle_id = args
        .bundle_id
        .clone()
        .unwrap_or_else(|| default_bundle_id(&dataset, &args));
    let data_dir = global.data_dir();
    let store =
        Store::open(&data_dir).with_context(|| format!("store in {}", data_dir.display()))?;
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| data_dir.join("runs").join(&bundle_id));
    // exported → training (all or none); `training` ones only when resuming.
    store
        .start_training(&entries, args.resume)
        .map_err(|err| match err {
            StoreError::NotTrainable {
                entry, ref state, ..
            } if state == "training" => anyhow!(
                "queue entry {entry} is training; only exported entries can be trained \
                 (use --resume to continue an interrupted run)"
            ),
            other => other.into(),
        })?;

    let exe = super::trainer::executable(global, args.sadp_train.as_deref());
    if let Err(err) = run_trainer(&exe, &args, &dataset, &out, init.as_deref()) {
        store.fail_training(&entries, &format!("training failed: {err:#}"))?;
        return Err(err);
    }
    let bundle = out.join("bundle");
    let policy_json = std::fs::read_to_string(bundle.join("policy.json")).with_context(|| {
        format!(
            "sadp-train finished but wrote no {}",
            bundle.join("policy.json").display()
        )
    })?;
    let policy: serde_json::Value = serde_json::from_str(&policy_json)
        .with_context(|| format!("{}", bundle.join("policy.json").display()))?;
    let mut provenance = policy
        .get("provenance")
        .cloned()
        .filter(serde_json::Value::is_object)
        .unwrap_or_else(|| serde_json::json!({}));
    provenance["tasks"] = serde_json::json!(tasks);
    let record = match store.register_bundle(&bundle_id, &bundle, &provenance) {
        Ok(record) => record,
        Err(err) => {
            store.fail_training(&entries, &format!("bundle registration failed: {err}"))?;
            return Err(err.into());
        }
    };
    store.finish_training(&entries, &bundle_id)?;
    println!(
        "bundle {} registered ({}), {} queue entries trained",
        record.id,
        record.path.display(),
        entries.len()
    );
    Ok(())
}

/// Why this run must not warm-start, whatever bundle there is.
fn init_skipped(args: &TrainArgs) -> Option<String> {
    if args.from_scratch {
        Some("--from-scratch".into())
    } else if args.resume {
        Some("--resume continues the run's own checkpoint".into())
    } else if args
        .extra
        .iter()
        .any(|a| a == "--init" || a.starts_with("--init="))
    {
        Some("--init is given to sadp-train after --".into())
    } else {
        None
    }
}

/// Queue entries named by the manifest's episodes (`queue_entry`); none for hand-made sets.
fn queue_entries(dataset: &Path) -> Result<Vec<QueueEntryId>> {
    let mut ids: Vec<QueueEntryId> = manifest_episodes(dataset)?
        .iter()
        .filter_map(|e| e.get("queue_entry")?.as_i64())
        .map(QueueEntryId)
        .collect();
    ids.sort();
    ids.dedup();
    Ok(ids)
}

fn default_bundle_id(dataset: &Path, args: &TrainArgs) -> String {
    let name = dataset
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "dataset".into());
    format!("{name}-{}-s{}", args.variant, args.seed)
}

/// The `sadp-train fit` command line (`init`: the bundle to warm-start from).
fn fit_command(
    exe: &Path,
    args: &TrainArgs,
    dataset: &Path,
    out: &Path,
    init: Option<&Path>,
) -> Command {
    let mut cmd = Command::new(exe);
    cmd.arg("fit").arg(dataset).args([
        "--variant",
        &args.variant,
        "--seed",
        &args.seed.to_string(),
        "--progress",
        "jsonl",
    ]);
    cmd.arg("--out").arg(out);
    if let Some(e) = args.epochs {
        cmd.args(["--epochs", &e.to_string()]);
    }
    if args.resume {
        cmd.arg("--resume");
    }
    if args.bf16 {
        cmd.arg("--bf16");
    }
    if args.procs > 1 {
        cmd.args(["--procs", &args.procs.to_string()]);
    }
    if let Some(dir) = init {
        cmd.arg("--init").arg(dir);
    }
    cmd.args(&args.extra);
    cmd
}

fn run_trainer(
    exe: &Path,
    args: &TrainArgs,
    dataset: &Path,
    out: &Path,
    init: Option<&Path>,
) -> Result<()> {
    super::trainer::run(
        fit_command(exe, args, dataset, out, init),
        "train {bar:30} step {pos}/{len} {msg} {eta}",
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::{Parser, Subcommand};

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        global: GlobalArgs,
        #[command(subcommand)]
        command: Sub,
    }

    #[derive(Subcommand)]
    enum Sub {
        Train(TrainArgs),
    }

    fn parse(args: &[&std::ffi::OsStr]) -> Result<(GlobalArgs, TrainArgs)> {
        let cli = Cli::try_parse_from(args)?;
        let Sub::Train(train) = cli.command;
        Ok((cli.global, train))
    }

    #[test]
    fn the_fit_command_passes_init_and_opt_outs_skip_it() -> Result<()> {
        let parse_train = |extra: &[&str]| {
            let mut v: Vec<&std::ffi::OsStr> =
                vec!["sadp-tui".as_ref(), "train".as_ref(), "set".as_ref()];
            v.extend(extra.iter().map(|s| std::ffi::OsStr::new(*s)));
            parse(&v).map(|(_, a)| a)
        };
        let a = parse_train(&[])?;
        assert_eq!(init_skipped(&a), None);
        let init = Path::new("/b/open_drawer");
        let cmd = fit_command(
            Path::new("sadp-train"),
            &a,
            Path::new("/d/set"),
            Path::new("/r/out"),
            Some(init),
        );
        let argv: Vec<String> = cmd
            .get_args()
            .map(|s| s.to_string_lossy().into_owned())
            .collect();
        assert_eq!(
            argv,
            [
                "fit",
                "/d/set",
                "--variant",
                "sadp",
                "--seed",
                "0",
                "--progress",
                "jsonl",
                "--out",
                "/r/out",
                "--init",
                "/b/open_drawer"
            ]
        );
        let cmd = fit_command(Path::new("t"), &a, Path::new("s"), Path::new("o"), None);
        assert!(
            !cmd.get_args().any(|s| s == "--init" || s == "--procs"),
            "no bundle, no --init; one process, no --procs"
        );
        let two = parse_train(&["--procs", "2"])?;
        let cmd = fit_command(Path::new("t"), &two, Path::new("s"), Path::new("o"), None);
        let argv: Vec<String> = cmd
            .get_args()
            .map(|s| s.to_string_lossy().into_owned())
            .collect();
        assert!(argv.windows(2).any(|w| w == ["--procs", "2"]), "{argv:?}");
        assert!(parse_train(&["--procs", "0"]).is_err());
        assert_eq!(
            init_skipped(&parse_train(&["--from-scratch"])?),
            Some("--from-scratch".into())
        );
        assert!(init_skipped(&parse_train(&["--resume"])?).is_some_and(|w| w.contains("--resume")));
        let hand = parse_train(&["--", "--init", "x"])?;
        assert!(init_skipped(&hand).is_some_and(|w| w.contains("--init")));
        Ok(())
    }

    /// The real trainer (workspace .venv) on a small synthetic set: the bundle is registered.
    #[test]
    fn trains_and_registers_a_bundle() -> Result<()> {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
        let python = root.join(".venv/bin/python");
        assert!(
            python.is_file(),
            "run `make setup` first: {} is missing",
            python.display()
        );
        let dir = tempfile::tempdir()?;
        let set = dir.path().join("set-a");
        let status = Command::new(&python)
            .args(["-c", "import sys; from sadp_train.synthetic import write_synthetic; write_synthetic(sys.argv[1], episodes=3, points=64)"])
            .arg(&set)
            .status()?;
        assert!(status.success());
        let store_dir = dir.path().join("data");
        let (global, train) = parse(&[
            "sadp-tui".as_ref(),
            "--store".as_ref(),
            store_dir.as_os_str(),
            "train".as_ref(),
            set.as_os_str(),
            "--epochs".as_ref(),
            "1".as_ref(),
            "--variant".as_ref(),
            "sg_index".as_ref(),
            "--".as_ref(),
            "--tiny".as_ref(),
            "--threads".as_ref(),
            "1".as_ref(),
        ])?;
        run(&global, train)?;
        let store = Store::open(&store_dir)?;
        let bundle = store.bundle("set-a-sg_index-s0")?;
        assert!(
            bundle.path.join("encoder.onnx").is_file()
                && bundle.path.join("parity.safetensors").is_file()
        );
        assert_eq!(bundle.provenance["seed"], 0);
        let tasks = &bundle.provenance["tasks"];
        assert!(
            tasks.as_array().is_some_and(|t| !t.is_empty()),
            "the store records the set's tasks: {tasks}"
        );
        assert!(
            bundle.provenance["dataset_manifest_sha256"]
                .as_str()
                .is_some_and(|h| h.len() == 64)
        );
        // A second run under the same id with a different bundle is refused clearly.
        let (global, again) = parse(&[
            "sadp-tui".as_ref(),
            "--store".as_ref(),
            store_dir.as_os_str(),
            "train".as_ref(),
            set.as_os_str(),
            "--epochs".as_ref(),
            "1".as_ref(),
            "--variant".as_ref(),
            "sg_index".as_ref(),
            "--seed".as_ref(),
            "0".as_ref(),
            "--out".as_ref(),
            dir.path().join("other").as_os_str(),
            "--".as_ref(),
            "--tiny".as_ref(),
        ])?;
        let err = run(&global, again)
            .err()
            .map(|e| format!("{e:#}"))
            .unwrap_or_default();
        assert!(err.contains("already registered"), "{err}");
        Ok(())
    }

    #[test]
    fn manifest_queue_entries_are_read() -> Result<()> {
        let dir = tempfile::tempdir()?;
        std::fs::write(
            dir.path().join("manifest.json"),
            r#"{"episodes":[{"queue_entry":4},{"queue_entry":2},{"queue_entry":4}],"texts":[]}"#,
        )?;
        assert_eq!(
            queue_entries(dir.path())?,
            vec![QueueEntryId(2), QueueEntryId(4)]
        );
        std::fs::write(
            dir.path().join("manifest.json"),
            r#"{"episodes":[{"file":"a"}]}"#,
        )?;
        assert!(queue_entries(dir.path())?.is_empty());
        Ok(())
    }
}
