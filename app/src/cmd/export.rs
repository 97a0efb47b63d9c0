//! `sadp-tui export`: the retraining queue → a training set (DESIGN.md §4.5): every `queued`
//! entry's latest label revision, texts embedded by the ONNX text encoder, written to
//! `--out DIR` as `dataset.safetensors` + `manifest.json`; the entries move to `exported`.
//! `--zarr FILE` then converts it to DP3's zarr layout with `sadp-train export-zarr` (run the way
//! `train` runs the trainer: `super::trainer`); `--lerobot DIR` writes it as a LeRobot v3.0
//! dataset with `sadp-lerobot export` (`super::lerobot`).

use std::path::{Path, PathBuf};
use std::process::Command;

use anyhow::{Context, Result, bail};
use indicatif::{ProgressBar, ProgressStyle};
use sadp_core::{HashTestEncoder, TextEncoder};
use sadp_sessions::{ExportProgress, Store, export_training_set};

use crate::config::GlobalArgs;

/// Options of `sadp-tui export`.
#[derive(Debug, clap::Args)]
pub(crate) struct ExportArgs {
    /// Output folder for dataset.safetensors + manifest.json (must not hold a training set yet).
    #[arg(long)]
    pub(crate) out: PathBuf,
    /// Text-encoder folder (model.onnx, tokenizer.json, encoder.json), made by `make setup`
    /// [default: the assets' models/text-encoder].
    #[arg(long, value_name = "DIR", conflicts_with = "test_encoder")]
    pub(crate) encoder: Option<PathBuf>,
    /// Embed texts with the deterministic hashing TEST encoder of dimension N instead of a
    /// language model. For tests only: a policy trained on it understands no text.
    #[arg(long, value_name = "N")]
    pub(crate) test_encoder: Option<usize>,
    /// Also write the training set as a zarr store in DP3's layout (data/point_cloud, state,
    /// action, meta/episode_ends: DP3 / diffusion_policy baselines), with `sadp-train
    /// export-zarr` (the assets' .venv, or $SADP_TRAIN). FILE must not exist.
    #[arg(long, value_name = "FILE")]
    pub(crate) zarr: Option<PathBuf>,
    /// Also write the training set as a LeRobot v3.0 dataset (observation.state, action,
    /// observation.points, subgoal columns; docs/FORMATS.md) through LeRobot's own API, with
    /// `sadp-lerobot export` (the assets' .venv-lerobot, or $SADP_LEROBOT). DIR must not exist.
    #[arg(long, value_name = "DIR")]
    pub(crate) lerobot: Option<PathBuf>,
}

pub(crate) fn run(global: &GlobalArgs, args: ExportArgs) -> Result<()> {
    // Refused before anything is exported: the queue entries move only once.
    let zarr = match &args.zarr {
        Some(path) => Some(zarr_target(
            path,
            &super::trainer::executable(global, None),
        )?),
        None => None,
    };
    let lerobot = match &args.lerobot {
        Some(dir) => Some(super::lerobot::export_target(
            dir,
            &super::lerobot::executable(global),
        )?),
        None => None,
    };
    let data_dir = global.data_dir();
    let _lock = super::lock_data_folder(global, "export")?;
    let store =
        Store::open(&data_dir).with_context(|| format!("store in {}", data_dir.display()))?;
    let encoder: Box<dyn TextEncoder> = match args.test_encoder {
        Some(0) => bail!("--test-encoder needs a dimension of at least 1"),
        Some(dim) => {
            tracing::warn!(
                "embedding texts with {} (dim {dim}), not a language model",
                HashTestEncoder::ID
            );
            Box::new(HashTestEncoder::new(dim))
        }
        None => {
            let assets = global.assets();
            let dir = match args.encoder {
                Some(dir) => dir,
                None => assets.text_encoder()?,
            };
            Box::new(
                sadp_policy::OnnxTextEncoder::load(&dir, assets.ort_dylib().as_deref())
                    .map_err(|e| anyhow::anyhow!("{e}"))
                    .with_context(|| {
                        format!(
                            "text encoder {} (run `make setup`, or pass --test-encoder N for tests)",
                            dir.display()
                        )
                    })?,
            )
        }
    };
    let bar = ProgressBar::new(0).with_style(
        ProgressStyle::with_template("export {bar:30} {pos}/{len} frames · {msg} {eta}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let mut progress = |p: ExportProgress| {
        bar.set_length(p.n_frames);
        bar.set_position(p.frames_done);
        bar.set_message(format!("episode {}/{}", p.episodes_done, p.n_episodes));
    };
    let report = export_training_set(&store, &args.out, encoder.as_ref(), &mut progress);
    bar.finish_and_clear();
    let report = report?;
    println!(
        "exported {} episodes, {} frames, {} texts ({} dim {}) to {} (sha256 {}), export {}",
        report.manifest.episodes.len(),
        report.manifest.n_frames,
        report.manifest.texts.len(),
        report.manifest.text_encoder.id,
        report.manifest.text_encoder.dim,
        report.dir.display(),
        report.manifest.dataset_sha256,
        report.export
    );
    let set = &report.dir;
    if let Some((path, exe)) = zarr {
        let rerun = format!(
            "sadp-train export-zarr {} --out {}",
            set.display(),
            path.display()
        );
        write_also(
            zarr_command(&exe, set, &path),
            "zarr {bar:30} {pos}/{len} frames {eta}",
            set,
            "the zarr store",
            &rerun,
        )?;
    }
    if let Some((dir, exe)) = lerobot {
        let rerun = format!(
            "sadp-lerobot export {} --out {}",
            set.display(),
            dir.display()
        );
        write_also(
            super::lerobot::export_command(&exe, set, &dir),
            "lerobot {bar:30} {pos}/{len} frames · {msg} {eta}",
            set,
            "the LeRobot dataset",
            &rerun,
        )?;
        println!("LeRobot v3.0 dataset in {}", dir.display());
    }
    Ok(())
}

/// Runs a writer of another format (a sidecar, `super::trainer::run`) on the exported set; its
/// failure says that the set is there, its entries exported, and the command that writes `what`.
fn write_also(cmd: Command, template: &str, set: &Path, what: &str, rerun: &str) -> Result<()> {
    super::trainer::run(cmd, template).with_context(|| {
        format!(
            "the training set is in {} (its entries exported), but {what} was not written; \
             rerun `{rerun}`",
            set.display()
        )
    })
}

/// The zarr store to write and the executable to write it with, refused in one line when the
/// store exists, its folder does not, or the executable is a path that is not there.
fn zarr_target(path: &Path, exe: &Path) -> Result<(PathBuf, PathBuf)> {
    super::trainer::check_fresh_output("--zarr", "zarr", path)?;
    super::trainer::check_executable("--zarr", "sadp-train", super::trainer::SADP_TRAIN_ENV, exe)?;
    Ok((path.to_path_buf(), exe.to_path_buf()))
}

/// `sadp-train export-zarr DIR --out FILE --progress jsonl`.
fn zarr_command(exe: &Path, dataset: &Path, zarr: &Path) -> Command {
    let mut cmd = Command::new(exe);
    cmd.arg("export-zarr").arg(dataset).arg("--out").arg(zarr);
    cmd.args(["--progress", "jsonl"]);
    cmd
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::{Parser, Subcommand};
    use sadp_sessions::QueueState;
    use std::ffi::OsStr;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        global: GlobalArgs,
        #[command(subcommand)]
        command: Sub,
    }

    #[derive(Subcommand)]
    enum Sub {
        Generate(super::super::generate::GenerateArgs),
        Review(super::super::review::ReviewArgs),
        Export(ExportArgs),
    }

    fn sadp_tui(store: &Path, args: &[&OsStr]) -> Result<()> {
        let mut argv: Vec<&OsStr> =
            vec!["sadp-tui".as_ref(), "--store".as_ref(), store.as_os_str()];
        argv.extend_from_slice(args);
        let cli = Cli::try_parse_from(argv)?;
        match cli.command {
            Sub::Generate(a) => super::super::generate::run(&cli.global, a),
            Sub::Review(a) => super::super::review::run(&cli.global, a),
            Sub::Export(a) => run(&cli.global, a),
        }
    }

    #[test]
    fn the_zarr_command_line_and_its_refusals() -> Result<()> {
        let cmd = zarr_command(
            Path::new("/v/sadp-train"),
            Path::new("/d/set"),
            Path::new("s.zarr"),
        );
        let argv: Vec<String> = cmd
            .get_args()
            .map(|s| s.to_string_lossy().into_owned())
            .collect();
        assert_eq!(
            argv,
            [
                "export-zarr",
                "/d/set",
                "--out",
                "s.zarr",
                "--progress",
                "jsonl"
            ]
        );
        let dir = tempfile::tempdir()?;
        let exe = dir.path().join("sadp-train");
        std::fs::write(&exe, "")?;
        let err =
            |r: Result<(PathBuf, PathBuf)>| r.err().map(|e| format!("{e:#}")).unwrap_or_default();
        assert!(err(zarr_target(dir.path(), &exe)).contains("already exists"));
        assert!(err(zarr_target(&dir.path().join("no/s.zarr"), &exe)).contains("no folder"));
        assert!(
            err(zarr_target(
                &dir.path().join("s.zarr"),
                &dir.path().join("none")
            ))
            .contains("run `make setup`")
        );
        zarr_target(&dir.path().join("s.zarr"), &exe)?;
        zarr_target(Path::new("relative-name.zarr"), Path::new("sadp-train"))?; // on PATH, in the working directory
        Ok(())
    }

    /// generate → review → export --zarr with the real trainer (workspace .venv): the zarr store
    /// is DP3's layout; an existing --zarr is refused before any entry is exported.
    #[test]
    fn export_writes_the_zarr_store_after_the_training_set() -> Result<()> {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
        assert!(
            root.join(".venv/bin/sadp-train").is_file(),
            "run `make setup` first"
        );
        let dir = tempfile::tempdir()?;
        let store = dir.path().join("data");
        let generate = [
            "generate",
            "--task",
            "open_drawer",
            "--episodes",
            "2",
            "--quiet",
        ];
        sadp_tui(&store, &generate.map(OsStr::new))?;
        sadp_tui(
            &store,
            &["review", "--accept-unreviewed", "--queue"].map(OsStr::new),
        )?;
        let (set, zarr) = (dir.path().join("set"), dir.path().join("set.zarr"));
        std::fs::create_dir(&zarr)?;
        let export = |out: &Path| -> Result<()> {
            let args = [
                "export".as_ref(),
                "--out".as_ref(),
                out.as_os_str(),
                "--test-encoder".as_ref(),
                "16".as_ref(),
                "--zarr".as_ref(),
                zarr.as_os_str(),
            ];
            sadp_tui(&store, &args)
        };
        let refused = export(&set)
            .err()
            .map(|e| format!("{e:#}"))
            .unwrap_or_default();
        assert!(refused.contains("already exists"), "{refused}");
        let entries = Store::open(&store)?.queue_entries(None)?;
        assert!(
            !set.exists()
                && !entries.is_empty()
                && entries.iter().all(|e| e.state == QueueState::Queued),
            "nothing exported"
        );
        std::fs::remove_dir(&zarr)?;
        export(&set)?;
        assert!(set.join("manifest.json").is_file());
        let attrs: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(zarr.join(".zattrs"))?)?;
        assert_eq!(attrs["format"], "sadp-dp3-zarr");
        assert_eq!(attrs["episodes"].as_array().map(Vec::len), Some(2));
        let pc: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(
            zarr.join("data/point_cloud/.zarray"),
        )?)?;
        assert_eq!(pc["zarr_format"], 2);
        assert_eq!(pc["shape"][1], 512);
        assert!(zarr.join("meta/episode_ends/.zarray").is_file());
        Ok(())
    }
}
