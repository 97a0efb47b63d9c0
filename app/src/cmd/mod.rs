//! One file per subcommand; each exposes `XArgs` (clap) and `run(&GlobalArgs, XArgs)`.

pub(crate) mod arm_scene;
pub(crate) mod calibrate;
pub(crate) mod eval;
pub(crate) mod eval_json;
pub(crate) mod eval_record;
pub(crate) mod eval_scenes;
pub(crate) mod export;
pub(crate) mod generate;
pub(crate) mod judge;
pub(crate) mod lerobot;
pub(crate) mod lerobot_episode;
pub(crate) mod metrics;
pub(crate) mod predict;
pub(crate) mod review;
pub(crate) mod setup;
pub(crate) mod takeover;
pub(crate) mod train;
pub(crate) mod trainer;
pub(crate) mod warm_start;
pub(crate) mod workstation;

/// Takes the data folder's writer lock for `command` (one writer per data folder, docs/
/// RELIABILITY.md): the workstation, `generate`, `review`, `export` and `import` hold it while
/// they run; `metrics`, `eval`, `train`, `calibrate` and `setup` run beside a writer without it.
/// A second writer is refused with one line naming the holder; the kernel drops the lock when
/// the process ends, however it ends.
pub(crate) fn lock_data_folder(
    global: &crate::config::GlobalArgs,
    command: &str,
) -> anyhow::Result<sadp_sessions::WriterLock> {
    Ok(sadp_sessions::WriterLock::acquire(
        &global.data_dir(),
        command,
    )?)
}

/// The folder a report goes to: `--out DIR`, else `<data folder>/reports/<kind>` (never the
/// working directory).
pub(crate) fn report_dir(
    global: &crate::config::GlobalArgs,
    out: Option<&std::path::Path>,
    kind: &str,
) -> std::path::PathBuf {
    out.map(std::path::Path::to_path_buf)
        .unwrap_or_else(|| global.data_dir().join("reports").join(kind))
}
