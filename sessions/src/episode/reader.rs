//! Reading episode files: `open` uses the summary and indexes (fast, reads no chunk), `recover`
//! scans a file without a summary up to its last complete chunk.

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::{Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

use mcap::sans_io::{SummaryReadEvent, SummaryReader, SummaryReaderOptions};
use sadp_core::EpisodeMeta;

use super::scan::{self, Assembler, ChunkSpan, Item, Kind, MAGIC, MAX_RECORD_BYTES};
use super::{EpisodeError, EventRecord, METADATA_NAME, StepRecord, TOPIC_FRAME};

/// One channel of an episode file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ChannelInfo {
    pub topic: String,
    /// Schema name, e.g. `foxglove.PointCloud`.
    pub schema: String,
    /// Messages on the channel (from the statistics; for a recovered file, `None`).
    pub messages: Option<u64>,
}

/// How much of an interrupted recording was recovered.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RecoveryReport {
    /// Frames in the complete chunks.
    pub frames: u64,
    pub complete_chunks: usize,
    /// Bytes of the file up to the end of the last intact record.
    pub valid_bytes: u64,
    pub file_len: u64,
    /// Why the scan stopped (e.g. `record at byte 123 cut off`).
    pub stopped_because: String,
    /// Each damaged region that was skipped (a chunk with a bad CRC, a damaged length), one
    /// line each; the intact chunks after it were kept.
    pub skipped: Vec<String>,
}

/// Every step and event of an episode, in recording order.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct EpisodeContents {
    pub steps: Vec<StepRecord>,
    pub events: Vec<EventRecord>,
}

/// An opened episode file: its metadata and index; frames are decoded on demand.
#[derive(Debug, Clone)]
pub struct EpisodeReader {
    path: PathBuf,
    meta: EpisodeMeta,
    finished: bool,
    n_frames: u64,
    channels: Vec<ChannelInfo>,
    kinds: HashMap<u16, Kind>,
    chunks: Vec<ChunkSpan>,
    file_len: u64,
    recovery: Option<RecoveryReport>,
}

/// Most steps reserved ahead of reading, whatever a file's counts claim.
const MAX_PREALLOCATED_STEPS: u64 = 4096;

fn open_file(path: &Path) -> Result<(File, u64), EpisodeError> {
    let mut file = File::open(path).map_err(|e| EpisodeError::io(path, "cannot open", e))?;
    let file_len = file
        .metadata()
        .map_err(|e| EpisodeError::io(path, "cannot stat", e))?
        .len();
    let mut magic = [0u8; 8];
    let n = file_len.min(8) as usize;
    if file.read_exact(&mut magic[..n]).is_ok() && n < 8 && magic[..n] == MAGIC[..n] {
        // Killed before the recorder's first write reached the disk.
        return Err(EpisodeError::Empty {
            path: path.to_path_buf(),
            len: file_len,
        });
    }
    if n < 8 || &magic != MAGIC {
        return Err(EpisodeError::NotMcap {
            path: path.to_path_buf(),
        });
    }
    Ok((file, file_len))
}

fn parse_meta(
    path: &Path,
    m: Option<BTreeMap<String, String>>,
) -> Result<(EpisodeMeta, bool), EpisodeError> {
    let m = m.ok_or_else(|| EpisodeError::Metadata {
        path: path.to_path_buf(),
        detail: "no such record".into(),
    })?;
    let meta = EpisodeMeta::from_metadata(&m).map_err(|e| EpisodeError::Metadata {
        path: path.to_path_buf(),
        detail: e.to_string(),
    })?;
    Ok((meta, m.get("complete").is_some_and(|v| v == "true")))
}

impl EpisodeReader {
    /// Opens a finished episode file through its summary: reads the footer, the summary section
    /// and the last `sadp.episode` record, no chunk. A file without a summary (interrupted
    /// recording) gives [`EpisodeError::NoSummary`]; use [`recover`](Self::recover) for it.
    pub fn open(path: &Path) -> Result<Self, EpisodeError> {
        let (mut file, file_len) = open_file(path)?;
        let mut tail = [0u8; 8];
        file.seek(SeekFrom::Start(file_len.saturating_sub(8)))
            .and_then(|_| file.read_exact(&mut tail))
            .map_err(|e| EpisodeError::io(path, "cannot read", e))?;
        if file_len < 16 + 29 || &tail != MAGIC {
            return Err(EpisodeError::NoSummary {
                path: path.to_path_buf(),
                len: file_len,
            });
        }
        let summary =
            read_summary(&mut file, path, file_len)?.ok_or_else(|| EpisodeError::NoSummary {
                path: path.to_path_buf(),
                len: file_len,
            })?;
        let mut kinds = HashMap::new();
        let mut channels = Vec::new();
        let mut frame_channel = None;
        let counts = summary.stats.as_ref().map(|s| &s.channel_message_counts);
        let mut ids: Vec<_> = summary.channels.keys().copied().collect();
        ids.sort_unstable();
        for id in ids {
            let c = &summary.channels[&id];
            let schema = c
                .schema
                .as_ref()
                .map(|s| s.name.clone())
                .unwrap_or_default();
            if c.topic == TOPIC_FRAME && schema == "sadp.Frame" {
                frame_channel = Some(id);
            }
            kinds.insert(id, Kind::of_topic(&c.topic));
            channels.push(ChannelInfo {
                topic: c.topic.clone(),
                schema,
                messages: counts.map(|m| m.get(&id).copied().unwrap_or(0)),
            });
        }
        let frame_channel = frame_channel.ok_or_else(|| {
            EpisodeError::corrupt(
                path,
                format!("no {TOPIC_FRAME} channel with schema sadp.Frame"),
            )
        })?;
        let n_frames = counts
            .map(|m| m.get(&frame_channel).copied().unwrap_or(0))
            .ok_or_else(|| EpisodeError::corrupt(path, "summary has no statistics record"))?;
        let last_meta = summary
            .metadata_indexes
            .iter()
            .filter(|m| m.name == METADATA_NAME)
            .max_by_key(|m| m.offset);
        let record = match last_meta {
            Some(idx) => {
                let (_, body) =
                    scan::read_record(&mut file, path, idx.offset, idx.length, file_len)?;
                scan::parse_metadata(path, idx.offset, &body)?
            }
            None => None,
        };
        let (meta, finished) = parse_meta(path, record)?;
        let mut chunks: Vec<ChunkSpan> = summary
            .chunk_indexes
            .iter()
            .map(|c| ChunkSpan {
                offset: c.chunk_start_offset,
                length: c.chunk_length,
                after_gap: false,
            })
            .collect();
        chunks.sort_by_key(|c| c.offset);
        if let Some(c) = chunks
            .iter()
            .find(|c| c.offset.saturating_add(c.length) > file_len)
        {
            return Err(EpisodeError::corrupt(
                path,
                format!(
                    "chunk index points past the end of the file (byte {})",
                    c.offset
                ),
            ));
        }
        Ok(Self {
            path: path.to_path_buf(),
            meta,
            finished,
            n_frames,
            channels,
            kinds,
            chunks,
            file_len,
            recovery: None,
        })
    }

    /// Reads an interrupted or damaged recording (no summary): keeps every intact chunk,
    /// skipping damaged ones, and reports how many frames they hold (see [`RecoveryReport`]).
    /// Also works on a finished file. A file cut off before its first record (0 bytes, or only
    /// its header) is [`EpisodeError::Empty`].
    pub fn recover(path: &Path) -> Result<Self, EpisodeError> {
        let (file, file_len) = open_file(path)?;
        let scan = scan::scan(path, file, file_len)?;
        if scan.metadata.is_none() && scan.chunks.is_empty() && scan.skipped.is_empty() {
            return Err(EpisodeError::Empty {
                path: path.to_path_buf(),
                len: file_len,
            });
        }
        let (meta, finished) = parse_meta(path, scan.metadata)?;
        let channels = scan
            .channels
            .iter()
            .map(|(_, topic, schema)| ChannelInfo {
                topic: topic.clone(),
                schema: schema.clone(),
                messages: None,
            })
            .collect();
        Ok(Self {
            path: path.to_path_buf(),
            meta,
            finished,
            n_frames: scan.frames,
            channels,
            kinds: scan.kinds,
            recovery: Some(RecoveryReport {
                frames: scan.frames,
                complete_chunks: scan.chunks.len(),
                valid_bytes: scan.valid_bytes,
                file_len,
                stopped_because: scan.stopped_because,
                skipped: scan.skipped,
            }),
            chunks: scan.chunks,
            file_len,
        })
    }

    /// [`open`](Self::open), falling back to [`recover`](Self::recover) for a file without a
    /// summary. [`recovery`](Self::recovery) tells which happened.
    pub fn open_or_recover(path: &Path) -> Result<Self, EpisodeError> {
        match Self::open(path) {
            Err(EpisodeError::NoSummary { .. }) => Self::recover(path),
            other => other,
        }
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The episode's metadata, from the last `sadp.episode` record (success is `None` for an
    /// interrupted recording).
    pub fn meta(&self) -> &EpisodeMeta {
        &self.meta
    }

    /// Number of frames (steps) in the file, or recovered from it.
    pub fn n_frames(&self) -> u64 {
        self.n_frames
    }

    /// The channels with their schemas (and message counts for finished files).
    pub fn channels(&self) -> &[ChannelInfo] {
        &self.channels
    }

    /// `Some` when the file was read by [`recover`](Self::recover).
    pub fn recovery(&self) -> Option<&RecoveryReport> {
        self.recovery.as_ref()
    }

    /// True when the recorder never wrote its final record (killed, or dropped without finish).
    pub fn is_interrupted(&self) -> bool {
        !self.finished
    }

    /// Decodes steps and events chunk by chunk, in recording order, handing each to `visit`:
    /// memory holds one chunk at a time.
    pub(crate) fn for_each(
        &self,
        mut visit: impl FnMut(Item) -> Result<(), EpisodeError>,
    ) -> Result<(), EpisodeError> {
        let mut file =
            File::open(&self.path).map_err(|e| EpisodeError::io(&self.path, "cannot open", e))?;
        let damaged = self
            .recovery
            .as_ref()
            .is_some_and(|r| !r.skipped.is_empty());
        let mut assembler = Assembler::new(self.kinds.clone()).lenient(damaged);
        for span in &self.chunks {
            if span.after_gap {
                assembler.gap();
            }
            let (opcode, body) = scan::read_record(
                &mut file,
                &self.path,
                span.offset,
                span.length,
                self.file_len,
            )?;
            if opcode != mcap::records::op::CHUNK {
                return Err(EpisodeError::corrupt(
                    &self.path,
                    format!(
                        "chunk index points at a non-chunk record (opcode {opcode:#04x}) at byte {}",
                        span.offset
                    ),
                ));
            }
            assembler.chunk(&self.path, span.offset, &body, &mut visit)?;
        }
        if assembler.frames != self.n_frames {
            return Err(EpisodeError::corrupt(
                &self.path,
                format!(
                    "{} frames decoded, the index promises {}",
                    assembler.frames, self.n_frames
                ),
            ));
        }
        Ok(())
    }

    /// Calls `visit` for each step in order (events are skipped), decoding one chunk at a time.
    pub fn for_each_step(
        &self,
        mut visit: impl FnMut(StepRecord) -> Result<(), EpisodeError>,
    ) -> Result<(), EpisodeError> {
        self.for_each(|item| match item {
            Item::Step(s) => visit(s),
            Item::Event(_) => Ok(()),
        })
    }

    /// Decodes every step and event.
    pub fn read(&self) -> Result<EpisodeContents, EpisodeError> {
        let mut out = EpisodeContents::default();
        self.for_each(|item| {
            match item {
                Item::Step(s) => out.steps.push(s),
                Item::Event(e) => out.events.push(e),
            }
            Ok(())
        })?;
        Ok(out)
    }

    /// Decodes every step.
    pub fn read_steps(&self) -> Result<Vec<StepRecord>, EpisodeError> {
        // The count comes from the file: reserve no more than a bounded amount on its word.
        let mut steps = Vec::with_capacity(self.n_frames.min(MAX_PREALLOCATED_STEPS) as usize);
        self.for_each_step(|s| {
            steps.push(s);
            Ok(())
        })?;
        Ok(steps)
    }
}

fn read_summary(
    file: &mut File,
    path: &Path,
    file_len: u64,
) -> Result<Option<mcap::Summary>, EpisodeError> {
    let mut reader = SummaryReader::new_with_options(
        SummaryReaderOptions::default()
            .with_file_size(file_len)
            .with_record_length_limit(MAX_RECORD_BYTES as usize),
    );
    while let Some(event) = reader.next_event() {
        let event =
            event.map_err(|e| EpisodeError::corrupt(path, format!("summary section: {e}")))?;
        match event {
            SummaryReadEvent::ReadRequest(n) => {
                let read = file
                    .read(reader.insert(n))
                    .map_err(|e| EpisodeError::io(path, "cannot read", e))?;
                reader.notify_read(read);
            }
            SummaryReadEvent::SeekRequest(to) => {
                let pos = file
                    .seek(to)
                    .map_err(|e| EpisodeError::io(path, "cannot seek", e))?;
                reader.notify_seeked(pos);
            }
        }
    }
    Ok(reader.finish())
}
