//! The episode recorder: writes steps and events as they happen; memory stays bounded by one
//! chunk whatever the episode length. A chunk is closed between two steps once it holds
//! `chunk_size` bytes or `chunk_duration` of recording, and then `fsync`ed: a kill or a power
//! cut loses at most the chunk in flight.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::time::Duration;

use mcap::records::{MessageHeader, Metadata};
use mcap::{Compression, WriteOptions, Writer};
use sadp_core::{CoreError, EpisodeMeta};

use super::codec;
use super::schemas::{self, ChannelSpec};
use super::{EpisodeError, EventLevel, METADATA_NAME, StepRecord};

/// Tunables of the recorder.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct WriterOptions {
    /// Uncompressed bytes after which the chunk is closed and synced (at the end of the step that
    /// crosses it): with `chunk_duration`, the most a kill can lose, and the bound on the
    /// recorder's buffered data.
    pub chunk_size: u64,
    /// Recording time (the frames' clock) after which the chunk is closed and synced, however
    /// small: a slow episode without images loses at most this much.
    pub chunk_duration: Duration,
    /// zstd compression level (0 = zstd default).
    pub compression_level: u32,
    /// `fsync` each closed chunk (the default). Off, a closed chunk is only handed to the OS and
    /// [`EpisodeWriter::frames_durable`] stays 0 until `finish`: for measuring what the sync
    /// costs (`make bench-fsync`, docs/PERFORMANCE.md), never for recording on a robot.
    pub sync_chunks: bool,
}

impl Default for WriterOptions {
    fn default() -> Self {
        Self {
            chunk_size: 512 * 1024,
            chunk_duration: Duration::from_secs(1),
            compression_level: 1,
            sync_chunks: true,
        }
    }
}

/// What [`EpisodeWriter::finish`] reports.
#[derive(Debug, Clone, PartialEq)]
pub struct FinishedEpisode {
    pub path: PathBuf,
    pub n_frames: u32,
    pub n_events: u32,
    pub meta: EpisodeMeta,
}

#[derive(Debug, Clone, Copy)]
struct Channels {
    frame: u16,
    points: u16,
    tcp: u16,
    rgb: Option<u16>,
    events: u16,
}

/// Records one episode file. Create it at the start of a rollout, call
/// [`write_step`](Self::write_step) each control step and [`write_event`](Self::write_event) on
/// events, then [`finish`](Self::finish). Dropping it without `finish` still closes the file
/// (summary, no final record: success stays `unknown`); a killed process leaves a file without a
/// summary, which [`super::EpisodeReader::recover`] reads up to its last complete chunk.
pub struct EpisodeWriter {
    path: PathBuf,
    mcap: Writer<BufWriter<File>>,
    /// The same open file, to `fsync` it after each closed chunk.
    sync: File,
    options: WriterOptions,
    meta: EpisodeMeta,
    channels: Channels,
    next_step: u32,
    /// Steps in chunks that are closed and synced.
    durable_steps: u32,
    /// Uncompressed message bytes in the open chunk, and the time of its first step.
    chunk_bytes: u64,
    chunk_start: Option<f64>,
    n_events: u32,
    sequence: u32,
    buf: Vec<u8>,
}

impl std::fmt::Debug for EpisodeWriter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("EpisodeWriter")
            .field("path", &self.path)
            .field("next_step", &self.next_step)
            .finish_non_exhaustive()
    }
}

impl EpisodeWriter {
    /// Creates a new episode file at `path` (never overwrites) and writes its header, the
    /// `sadp.episode` metadata (success `unknown` until [`finish`](Self::finish)) and the channels.
    pub fn create(path: &Path, meta: &EpisodeMeta) -> Result<Self, EpisodeError> {
        Self::create_with_options(path, meta, WriterOptions::default())
    }

    /// [`create`](Self::create) with explicit options.
    pub fn create_with_options(
        path: &Path,
        meta: &EpisodeMeta,
        options: WriterOptions,
    ) -> Result<Self, EpisodeError> {
        let file = File::create_new(path).map_err(|e| {
            if e.kind() == std::io::ErrorKind::AlreadyExists {
                EpisodeError::Exists {
                    path: path.to_path_buf(),
                }
            } else {
                EpisodeError::io(path, "cannot create", e)
            }
        })?;
        let sync = file
            .try_clone()
            .map_err(|e| EpisodeError::io(path, "cannot open", e))?;
        // Chunks are closed by `write_step` (between steps, then synced), never by the library.
        let opts = WriteOptions::new()
            .compression(Some(Compression::Zstd))
            .compression_level(options.compression_level)
            .compression_threads(0)
            .chunk_size(None)
            .profile("")
            .library(sadp_core::RECORDER_VERSION);
        let err = |e| EpisodeError::write(path, e);
        let mut mcap = opts.create(BufWriter::new(file)).map_err(err)?;
        let mut started = meta.clone();
        started.success = None;
        mcap.write_metadata(&Metadata {
            name: METADATA_NAME.into(),
            metadata: started.to_metadata(),
        })
        .map_err(err)?;
        let add = |mcap: &mut Writer<BufWriter<File>>, spec: ChannelSpec| {
            let schema =
                mcap.add_schema(spec.schema, schemas::SCHEMA_ENCODING, spec.descriptor_set)?;
            mcap.add_channel(
                schema,
                spec.topic,
                schemas::MESSAGE_ENCODING,
                &BTreeMap::new(),
            )
        };
        let channels = Channels {
            frame: add(&mut mcap, schemas::FRAME).map_err(err)?,
            points: add(&mut mcap, schemas::TARGET_POINTS).map_err(err)?,
            tcp: add(&mut mcap, schemas::TCP).map_err(err)?,
            rgb: None,
            events: add(&mut mcap, schemas::EVENTS).map_err(err)?,
        };
        // Put header, metadata, schemas and channels on disk now (and the file's name in its
        // folder), so that even a recorder killed before its first chunk leaves a file that names
        // its episode.
        mcap.flush().map_err(err)?;
        sync.sync_data()
            .map_err(|e| EpisodeError::io(path, "cannot sync", e))?;
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            sadp_core::durable::sync_dir(dir)
                .map_err(|e| EpisodeError::io(path, "cannot sync its folder", e))?;
        }
        Ok(Self {
            path: path.to_path_buf(),
            mcap,
            sync,
            options: WriterOptions {
                chunk_size: options.chunk_size.max(4096),
                ..options
            },
            meta: meta.clone(),
            channels,
            next_step: 0,
            durable_steps: 0,
            chunk_bytes: 0,
            chunk_start: None,
            n_events: 0,
            sequence: 0,
            buf: Vec::with_capacity(8 * 1024),
        })
    }

    /// The file being written.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Steps written so far.
    pub fn frames_written(&self) -> u32 {
        self.next_step
    }

    /// Steps in closed, `fsync`ed chunks: what a kill or a power cut cannot take away.
    pub fn frames_durable(&self) -> u32 {
        self.durable_steps
    }

    /// Validates and records one step. Steps must come in order (`frame.step` = 0, 1, 2, …).
    /// The `/sadp/frame` message is written last, so a frame found in a complete chunk always has
    /// its points, pose and image in the same or an earlier chunk.
    pub fn write_step(&mut self, step: &StepRecord) -> Result<(), EpisodeError> {
        self.validate(step)?;
        let t_ns = codec::log_time_ns(step.frame.t);
        let mut buf = std::mem::take(&mut self.buf);
        codec::encode_points(&step.target_points, t_ns, &mut buf);
        let result = self.put(self.channels.points, t_ns, &buf).and_then(|()| {
            codec::encode_tcp(&step.tcp, t_ns, &mut buf);
            self.put(self.channels.tcp, t_ns, &buf)
        });
        let result = result.and_then(|()| match &step.rgb {
            Some(img) => {
                let channel = self.rgb_channel()?;
                codec::encode_rgb(img, t_ns, &mut buf);
                self.put(channel, t_ns, &buf)
            }
            None => Ok(()),
        });
        let result = result.and_then(|()| {
            codec::encode_frame(&step.frame, t_ns, &mut buf);
            self.put(self.channels.frame, t_ns, &buf)
        });
        self.buf = buf;
        result?;
        self.next_step += 1;
        let start = *self.chunk_start.get_or_insert(step.frame.t);
        if self.chunk_bytes >= self.options.chunk_size
            || step.frame.t - start >= self.options.chunk_duration.as_secs_f64()
        {
            self.close_chunk()?;
        }
        Ok(())
    }

    /// Closes the open chunk (with its message indexes), flushes it and `fsync`s the file.
    fn close_chunk(&mut self) -> Result<(), EpisodeError> {
        self.mcap
            .flush()
            .map_err(|e| EpisodeError::write(&self.path, e))?;
        if self.options.sync_chunks {
            self.sync
                .sync_data()
                .map_err(|e| EpisodeError::io(&self.path, "cannot sync", e))?;
            self.durable_steps = self.next_step;
        }
        self.chunk_bytes = 0;
        self.chunk_start = None;
        Ok(())
    }

    /// Records an event (subgoal switch, operator override, e-stop, error) at time `t` seconds.
    pub fn write_event(
        &mut self,
        t: f64,
        level: EventLevel,
        text: &str,
    ) -> Result<(), EpisodeError> {
        if !t.is_finite() {
            return Err(EpisodeError::InvalidStep {
                path: self.path.clone(),
                step: self.next_step,
                source: CoreError::InvalidField {
                    field: "event.t".into(),
                    value: t.to_string(),
                    reason: "must be finite".into(),
                },
            });
        }
        let t_ns = codec::log_time_ns(t);
        let mut buf = std::mem::take(&mut self.buf);
        codec::encode_event(level, text, t_ns, &mut buf);
        let result = self.put(self.channels.events, t_ns, &buf);
        self.buf = buf;
        result?;
        self.n_events += 1;
        Ok(())
    }

    /// Closes the episode: writes the final `sadp.episode` record (with `success`), the summary,
    /// the indexes and the footer. The reader takes the last `sadp.episode` record.
    pub fn finish(mut self, success: Option<bool>) -> Result<FinishedEpisode, EpisodeError> {
        let path = self.path.clone();
        let err = |e| EpisodeError::write(&path, e);
        self.meta.success = success;
        let mut record = self.meta.to_metadata();
        record.insert("n_frames".into(), self.next_step.to_string());
        record.insert("complete".into(), "true".into());
        self.mcap
            .write_metadata(&Metadata {
                name: METADATA_NAME.into(),
                metadata: record,
            })
            .map_err(err)?;
        self.mcap.finish().map_err(err)?;
        let mut inner = self.mcap.into_inner();
        std::io::Write::flush(&mut inner)
            .map_err(|e| EpisodeError::io(&path, "cannot write", e))?;
        inner
            .get_ref()
            .sync_all()
            .map_err(|e| EpisodeError::io(&path, "cannot sync", e))?;
        Ok(FinishedEpisode {
            path,
            n_frames: self.next_step,
            n_events: self.n_events,
            meta: self.meta,
        })
    }

    fn validate(&self, step: &StepRecord) -> Result<(), EpisodeError> {
        let invalid = |source| EpisodeError::InvalidStep {
            path: self.path.clone(),
            step: step.frame.step,
            source,
        };
        if step.frame.step != self.next_step {
            return Err(EpisodeError::StepOutOfOrder {
                path: self.path.clone(),
                expected: self.next_step,
                got: step.frame.step,
            });
        }
        step.frame.validate().map_err(invalid)?;
        if let Some(i) = step
            .target_points
            .iter()
            .position(|p| p.iter().any(|v| !v.is_finite()))
        {
            return Err(invalid(CoreError::InvalidField {
                field: format!("target_points[{i}]"),
                value: format!("{:?}", step.target_points[i]),
                reason: "must be finite".into(),
            }));
        }
        sadp_core::check_finite("tcp", &step.tcp.to_array()).map_err(invalid)?;
        if let Some(img) = &step.rgb {
            let expected = img.width as usize * img.height as usize * 3;
            if img.data.len() != expected {
                return Err(invalid(CoreError::InvalidField {
                    field: "rgb.data".into(),
                    value: format!("{} bytes", img.data.len()),
                    reason: format!(
                        "expected {expected} bytes for {}x{} RGB",
                        img.width, img.height
                    ),
                }));
            }
        }
        Ok(())
    }

    fn rgb_channel(&mut self) -> Result<u16, EpisodeError> {
        if let Some(id) = self.channels.rgb {
            return Ok(id);
        }
        let spec = schemas::RGB;
        let err = |e| EpisodeError::write(&self.path, e);
        let schema = self
            .mcap
            .add_schema(spec.schema, schemas::SCHEMA_ENCODING, spec.descriptor_set)
            .map_err(err)?;
        let id = self
            .mcap
            .add_channel(
                schema,
                spec.topic,
                schemas::MESSAGE_ENCODING,
                &BTreeMap::new(),
            )
            .map_err(err)?;
        self.channels.rgb = Some(id);
        Ok(id)
    }

    fn put(&mut self, channel_id: u16, t_ns: u64, data: &[u8]) -> Result<(), EpisodeError> {
        let header = MessageHeader {
            channel_id,
            sequence: self.sequence,
            log_time: t_ns,
            publish_time: t_ns,
        };
        self.sequence = self.sequence.wrapping_add(1);
        self.chunk_bytes += data.len() as u64 + 31;
        self.mcap
            .write_to_known_channel(&header, data)
            .map_err(|e| EpisodeError::write(&self.path, e))
    }
}
