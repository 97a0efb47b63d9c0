//! LeRobot v3.0 datasets out and in, through LeRobot's own `LeRobotDataset` (the
//! `lerobot-dataset` package) in `.venv-lerobot`, a venv of its own (docs/FORMATS.md, "LeRobot
//! export and import"): `sadp-tui export --lerobot DIR` runs `sadp-lerobot export` on the training
//! set just exported; `sadp-tui import lerobot DIR` runs `sadp-lerobot read` (the dataset loaded
//! by `LeRobotDataset` into episodes.json + one safetensors file per episode, a scratch folder in
//! the data folder) and writes each episode as an MCAP episode file the way `generate` does
//! (`lerobot_episode`), registered with its subgoal labels when the dataset has them.

use std::path::{Path, PathBuf};
use std::process::Command;

use anyhow::{Context, Result, bail};
use sadp_core::TaskId;
use sadp_sessions::Store;

use super::lerobot_episode::{ReadEpisode, ReadSummary, write_episode};
use crate::config::GlobalArgs;

/// The environment variable that names the `sadp-lerobot` executable.
pub(crate) const SADP_LEROBOT_ENV: &str = "SADP_LEROBOT";

/// `$SADP_LEROBOT`, else the assets' `.venv-lerobot/bin/sadp-lerobot`, else `sadp-lerobot` on PATH.
pub(crate) fn executable(global: &GlobalArgs) -> PathBuf {
    std::env::var_os(SADP_LEROBOT_ENV)
        .filter(|v| !v.is_empty())
        .map(PathBuf::from)
        .unwrap_or_else(|| global.assets().sadp_lerobot())
}

/// `super::trainer::check_executable` for sadp-lerobot.
fn check_executable(flag: &str, exe: &Path) -> Result<()> {
    super::trainer::check_executable(
        flag,
        "sadp-lerobot (LeRobot's dataset API in .venv-lerobot)",
        SADP_LEROBOT_ENV,
        exe,
    )
}

/// The dataset folder `export --lerobot` writes and the executable that writes it, refused in one
/// line when the folder exists, its parent does not, or the executable is missing.
pub(crate) fn export_target(dir: &Path, exe: &Path) -> Result<(PathBuf, PathBuf)> {
    super::trainer::check_fresh_output("--lerobot", "LeRobot", dir)?;
    check_executable("--lerobot", exe)?;
    Ok((dir.to_path_buf(), exe.to_path_buf()))
}

/// `sadp-lerobot export SET --out DIR --progress jsonl`.
pub(crate) fn export_command(exe: &Path, set: &Path, dir: &Path) -> Command {
    let mut cmd = Command::new(exe);
    cmd.arg("export").arg(set).arg("--out").arg(dir);
    cmd.args(["--progress", "jsonl"]);
    cmd
}

/// Options of `sadp-tui import`.
#[derive(Debug, clap::Args)]
pub(crate) struct ImportArgs {
    #[command(subcommand)]
    pub(crate) source: ImportSource,
}

/// Where episodes are imported from.
#[derive(Debug, clap::Subcommand)]
pub(crate) enum ImportSource {
    /// A LeRobot v3.0 dataset folder (meta/info.json, data/): each episode into the store as an
    /// episode file, labelled from its `subgoal_index` / `subgoal` columns when it has them.
    Lerobot(ImportLerobotArgs),
}

/// Options of `sadp-tui import lerobot`.
#[derive(Debug, clap::Args)]
pub(crate) struct ImportLerobotArgs {
    /// The dataset folder.
    pub(crate) dir: PathBuf,
    /// The task family (scene) of the episodes, e.g. open_drawer: names their scene and the plan's
    /// objects [default: the scene sadp recorded (meta/sadp.json), else `lerobot`].
    #[arg(long)]
    pub(crate) task: Option<String>,
}

pub(crate) fn run_import(global: &GlobalArgs, args: ImportArgs) -> Result<()> {
    let ImportSource::Lerobot(args) = args.source;
    let task = args.task.as_deref().map(str::parse::<TaskId>).transpose()?;
    let exe = executable(global);
    import_target(&args.dir, &exe)?;
    let data_dir = global.data_dir();
    let _lock = super::lock_data_folder(global, "import")?;
    let store =
        Store::open(&data_dir).with_context(|| format!("store in {}", data_dir.display()))?;
    let work = data_dir
        .join("tmp")
        .join(format!("lerobot-import-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&work);
    std::fs::create_dir_all(&work).with_context(|| format!("creating {}", work.display()))?;
    let result = import(&store, &exe, &args.dir, &work, task);
    let _ = std::fs::remove_dir_all(&work);
    let (n, frames, labelled) = result?;
    println!(
        "imported {n} episodes ({frames} frames, {labelled} labelled) from LeRobot dataset {} into {}",
        args.dir.display(),
        store.data_dir().display()
    );
    Ok(())
}

/// Refuses, before anything is read or written, a folder that is not a LeRobot dataset and a
/// missing sadp-lerobot.
pub(crate) fn import_target(dir: &Path, exe: &Path) -> Result<()> {
    if !dir.is_dir() {
        bail!("import lerobot {}: no such folder", dir.display());
    }
    if !dir.join("meta/info.json").is_file() {
        bail!(
            "import lerobot {}: not a LeRobot dataset (no meta/info.json)",
            dir.display()
        );
    }
    check_executable("import lerobot", exe)
}

/// Reads the dataset with `sadp-lerobot read` into `work`, then writes and registers every
/// episode: (episodes, frames, labelled episodes). The whole dataset is read and checked before
/// the first episode file is written.
fn import(
    store: &Store,
    exe: &Path,
    dir: &Path,
    work: &Path,
    task: Option<TaskId>,
) -> Result<(usize, usize, usize)> {
    let mut cmd = Command::new(exe);
    cmd.arg("read").arg(dir).arg("--out").arg(work);
    super::trainer::run(cmd, "read {bar:30} {pos}/{len} {msg}")
        .with_context(|| format!("reading LeRobot dataset {}", dir.display()))?;
    let summary_path = work.join("episodes.json");
    let summary: ReadSummary = serde_json::from_str(
        &std::fs::read_to_string(&summary_path)
            .with_context(|| format!("reading {}", summary_path.display()))?,
    )
    .with_context(|| {
        format!(
            "{}: not the output of sadp-lerobot read",
            summary_path.display()
        )
    })?;
    for warning in &summary.warnings {
        eprintln!("import lerobot: {warning}");
    }
    let name = dir
        .file_name()
        .map(|n| {
            n.to_string_lossy()
                .replace(|c: char| !c.is_alphanumeric(), "_")
        })
        .unwrap_or_else(|| "dataset".into());
    // Every episode's tensors and plan are checked before any file is written.
    let episodes: Vec<ReadEpisode> = summary
        .episodes
        .iter()
        .map(|ep| ReadEpisode::load(work, ep, &summary, task))
        .collect::<Result<_>>()?;
    std::fs::create_dir_all(store.episodes_dir())
        .with_context(|| format!("creating {}", store.episodes_dir().display()))?;
    let (mut frames, mut labelled) = (0, 0);
    for ep in &episodes {
        let source = format!("LeRobot dataset {} episode {}", dir.display(), ep.index);
        let written = write_episode(store, ep, &name, &source)
            .with_context(|| format!("importing episode {} of {}", ep.index, dir.display()))?;
        frames += ep.n_frames();
        labelled += usize::from(written.labelled);
    }
    Ok((episodes.len(), frames, labelled))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn err(r: Result<impl Sized>) -> String {
        r.err().map(|e| format!("{e:#}")).unwrap_or_default()
    }

    #[test]
    fn the_export_and_import_refusals_are_one_line_each() -> Result<()> {
        let dir = tempfile::tempdir()?;
        let exe = dir.path().join("sadp-lerobot");
        std::fs::write(&exe, "")?;
        let missing = dir.path().join("none/sadp-lerobot");
        // export --lerobot
        let e = err(export_target(dir.path(), &exe));
        assert_eq!(
            e,
            format!(
                "--lerobot {}: already exists (a LeRobot export is never overwritten)",
                dir.path().display()
            )
        );
        assert!(err(export_target(&dir.path().join("no/ds"), &exe)).contains(": no folder "));
        let e = err(export_target(&dir.path().join("ds"), &missing));
        assert!(
            e.starts_with("--lerobot needs sadp-lerobot") && e.contains("run `make setup`"),
            "{e}"
        );
        export_target(&dir.path().join("ds"), &exe)?;
        export_target(Path::new("relative-ds"), Path::new("sadp-lerobot"))?;
        // import lerobot
        let ds = dir.path().join("ds");
        assert!(err(import_target(&ds, &exe)).ends_with("ds: no such folder"));
        std::fs::create_dir_all(ds.join("meta"))?;
        assert!(
            err(import_target(&ds, &exe))
                .ends_with("ds: not a LeRobot dataset (no meta/info.json)")
        );
        std::fs::write(ds.join("meta/info.json"), "{}")?;
        assert!(err(import_target(&ds, &missing)).starts_with("import lerobot needs sadp-lerobot"));
        import_target(&ds, &exe)?;
        for e in [
            err(export_target(dir.path(), &exe)),
            err(import_target(&ds, &missing)),
        ] {
            assert_eq!(e.lines().count(), 1, "{e}");
        }
        Ok(())
    }

    #[test]
    fn the_export_command_line() {
        let cmd = export_command(
            Path::new("/v/sadp-lerobot"),
            Path::new("/d/set"),
            Path::new("ds"),
        );
        let argv: Vec<String> = cmd
            .get_args()
            .map(|s| s.to_string_lossy().into_owned())
            .collect();
        assert_eq!(
            argv,
            ["export", "/d/set", "--out", "ds", "--progress", "jsonl"]
        );
    }
}
