//! Where recordings go: the sessions crate's episode writer as the recorder's sink, created in
//! the robot worker by a [`SinkFactory`] the app hands over with `RobotCmd::Begin`.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};

use sadp_core::EpisodeMeta;
use sadp_sessions::{EpisodeWriter, EventLevel, StepRecord};

use crate::recorder::{EpisodeSink, StepData};

/// Builds the episode sink for a new recording (in the worker thread).
pub(crate) type SinkFactory =
    Box<dyn FnOnce(&EpisodeMeta) -> anyhow::Result<Box<dyn EpisodeSink>> + Send>;

/// The episode writer of the sessions crate as a recorder sink.
struct WriterSink(EpisodeWriter);

impl EpisodeSink for WriterSink {
    fn write_step(&mut self, step: StepData) -> Result<()> {
        let record = StepRecord {
            tcp: step.obs.proprio.tcp,
            target_points: step.obs.target_points,
            rgb: step.obs.rgb,
            frame: step.frame,
        };
        let step = record.frame.step;
        self.0.write_step(&record)?;
        // What a kill cannot take away (the SIGKILL soak reads these: `RUST_LOG=…sink=debug`).
        tracing::debug!(step, durable = self.0.frames_durable(), "step recorded");
        Ok(())
    }

    fn write_event(&mut self, t: f64, text: &str, error: bool) -> Result<()> {
        let level = if error {
            EventLevel::Error
        } else {
            EventLevel::Info
        };
        self.0.write_event(t, level, text).map_err(Into::into)
    }

    fn finish(self: Box<Self>, success: Option<bool>) -> Result<PathBuf> {
        Ok(self.0.finish(success)?.path)
    }
}

/// A factory that creates `<data>/episodes/<time>-<scene>[-teleop].mcap` in the recorder.
pub(crate) fn sink_factory(data_dir: PathBuf, teleop: bool) -> SinkFactory {
    Box::new(move |meta: &EpisodeMeta| {
        let dir = data_dir.join("episodes");
        std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
        let stamp = meta.start_time.replace([':', '-'], "");
        let base = format!(
            "{stamp}-{}-s{}{}",
            meta.scene,
            meta.seed,
            if teleop { "-teleop" } else { "" }
        );
        let path = unique_path(&dir, &base);
        let writer = EpisodeWriter::create(&path, meta)
            .with_context(|| format!("creating episode file {}", path.display()))?;
        Ok(Box::new(WriterSink(writer)) as Box<dyn EpisodeSink>)
    })
}

fn unique_path(dir: &Path, base: &str) -> PathBuf {
    let mut path = dir.join(format!("{base}.mcap"));
    let mut n = 1;
    while path.exists() {
        path = dir.join(format!("{base}-{n}.mcap"));
        n += 1;
    }
    path
}
