//! `sadp-tui export`: the retraining queue → a training set (DESIGN.md §4.5): every `queued`
//! entry's latest label revision, texts embedded by the ONNX text encoder, written to
//! `--out DIR` as `dataset.safetensors` + `manifest.json`; the entries move to `exported`.

use std::path::PathBuf;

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
}

pub(crate) fn run(global: &GlobalArgs, args: ExportArgs) -> Result<()> {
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
    Ok(())
}
