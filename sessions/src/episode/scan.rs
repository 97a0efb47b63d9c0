//! Low-level record access: reading one record at an offset, decoding a chunk's messages, and the
//! linear scan that recovers a file without a summary up to its last complete chunk.

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::{BufReader, Read, Seek, SeekFrom};
use std::path::Path;

use mcap::records::{Record, op};

use super::codec;
use super::{
    EpisodeError, EventRecord, METADATA_NAME, StepRecord, TOPIC_EVENTS, TOPIC_FRAME, TOPIC_RGB,
    TOPIC_TARGET_POINTS, TOPIC_TCP,
};

pub(crate) const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";
const RECORD_HEADER: u64 = 9;

/// Where a chunk record lies in the file (offset of its opcode, total length with prefix).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct ChunkSpan {
    pub(crate) offset: u64,
    pub(crate) length: u64,
}

/// What a channel id carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Kind {
    Frame,
    Points,
    Tcp,
    Rgb,
    Events,
    Other,
}

impl Kind {
    pub(crate) fn of_topic(topic: &str) -> Self {
        match topic {
            TOPIC_FRAME => Self::Frame,
            TOPIC_TARGET_POINTS => Self::Points,
            TOPIC_TCP => Self::Tcp,
            TOPIC_RGB => Self::Rgb,
            TOPIC_EVENTS => Self::Events,
            _ => Self::Other,
        }
    }
}

/// Reads the record at `span` and returns its opcode and body.
pub(crate) fn read_record(
    file: &mut File,
    path: &Path,
    offset: u64,
    length: u64,
    file_len: u64,
) -> Result<(u8, Vec<u8>), EpisodeError> {
    if length < RECORD_HEADER || offset.saturating_add(length) > file_len {
        return Err(EpisodeError::corrupt(
            path,
            format!(
                "record at byte {offset} (length {length}) lies outside the file ({file_len} bytes)"
            ),
        ));
    }
    file.seek(SeekFrom::Start(offset))
        .map_err(|e| EpisodeError::io(path, "cannot seek", e))?;
    let mut bytes = vec![0u8; length as usize];
    file.read_exact(&mut bytes)
        .map_err(|e| EpisodeError::io(path, "cannot read", e))?;
    let opcode = bytes[0];
    let body_len = u64::from_le_bytes(bytes[1..9].try_into().unwrap_or([0; 8]));
    if body_len != length - RECORD_HEADER {
        return Err(EpisodeError::corrupt(
            path,
            format!(
                "record at byte {offset}: length field {body_len} does not match the index ({})",
                length - RECORD_HEADER
            ),
        ));
    }
    bytes.drain(..RECORD_HEADER as usize);
    Ok((opcode, bytes))
}

/// Parses a metadata record body; `None` when it is not `sadp.episode`.
pub(crate) fn parse_metadata(
    path: &Path,
    offset: u64,
    body: &[u8],
) -> Result<Option<BTreeMap<String, String>>, EpisodeError> {
    match mcap::parse_record(op::METADATA, body) {
        Ok(Record::Metadata(m)) if m.name == METADATA_NAME => Ok(Some(m.metadata)),
        Ok(_) => Ok(None),
        Err(e) => Err(EpisodeError::corrupt(
            path,
            format!("metadata record at byte {offset}: {e}"),
        )),
    }
}

/// Turns the messages of chunks into steps and events, in file order.
pub(crate) struct Assembler {
    kinds: HashMap<u16, Kind>,
    points: Option<Vec<[f32; 3]>>,
    tcp: Option<sadp_core::Pose>,
    rgb: Option<sadp_core::RgbImage>,
    pub(crate) frames: u64,
}

/// What one decoded message became.
pub(crate) enum Item {
    Step(StepRecord),
    Event(EventRecord),
}

impl Assembler {
    pub(crate) fn new(kinds: HashMap<u16, Kind>) -> Self {
        Self {
            kinds,
            points: None,
            tcp: None,
            rgb: None,
            frames: 0,
        }
    }

    /// Decodes the chunk record body at `offset`, calling `emit` for each step and event.
    pub(crate) fn chunk(
        &mut self,
        path: &Path,
        offset: u64,
        body: &[u8],
        emit: &mut dyn FnMut(Item) -> Result<(), EpisodeError>,
    ) -> Result<(), EpisodeError> {
        let bad = |detail: String| {
            EpisodeError::corrupt(path, format!("chunk at byte {offset}: {detail}"))
        };
        let (header, data) = match mcap::parse_record(op::CHUNK, body) {
            Ok(Record::Chunk { header, data }) => (header, data),
            Ok(_) => return Err(bad("not a chunk record".into())),
            Err(e) => return Err(bad(e.to_string())),
        };
        let reader = mcap::read::ChunkReader::new(header, &data).map_err(|e| bad(e.to_string()))?;
        for record in reader {
            match record.map_err(|e| bad(e.to_string()))? {
                Record::Channel(c) => {
                    self.kinds.insert(c.id, Kind::of_topic(&c.topic));
                }
                Record::Message { header, data } => {
                    let kind = self.kinds.get(&header.channel_id).copied().ok_or_else(|| {
                        bad(format!("message on unknown channel {}", header.channel_id))
                    })?;
                    self.message(kind, header.log_time, &data, emit)
                        .map_err(|e| match e {
                            Decode::Bad(d) => bad(d),
                            Decode::Sink(e) => e,
                        })?;
                }
                _ => {}
            }
        }
        Ok(())
    }

    fn message(
        &mut self,
        kind: Kind,
        log_time: u64,
        data: &[u8],
        emit: &mut dyn FnMut(Item) -> Result<(), EpisodeError>,
    ) -> Result<(), Decode> {
        match kind {
            Kind::Points => self.points = Some(codec::decode_points(data).map_err(Decode::Bad)?),
            Kind::Tcp => self.tcp = Some(codec::decode_tcp(data).map_err(Decode::Bad)?),
            Kind::Rgb => self.rgb = Some(codec::decode_rgb(data).map_err(Decode::Bad)?),
            Kind::Events => {
                let (level, text, _) = codec::decode_event(data).map_err(Decode::Bad)?;
                emit(Item::Event(EventRecord {
                    t: log_time as f64 / 1e9,
                    level,
                    text,
                }))
                .map_err(Decode::Sink)?;
            }
            Kind::Frame => {
                let frame = codec::decode_frame(data).map_err(Decode::Bad)?;
                let missing = |topic: &str| {
                    Decode::Bad(format!(
                        "step {}: no {topic} message before its frame",
                        frame.step
                    ))
                };
                let target_points = self
                    .points
                    .take()
                    .ok_or_else(|| missing(TOPIC_TARGET_POINTS))?;
                let tcp = self.tcp.take().ok_or_else(|| missing(TOPIC_TCP))?;
                self.frames += 1;
                emit(Item::Step(StepRecord {
                    frame,
                    target_points,
                    tcp,
                    rgb: self.rgb.take(),
                }))
                .map_err(Decode::Sink)?;
            }
            Kind::Other => {}
        }
        Ok(())
    }
}

enum Decode {
    Bad(String),
    Sink(EpisodeError),
}

/// The result of scanning a file without a summary.
#[derive(Debug)]
pub(crate) struct Scan {
    pub(crate) chunks: Vec<ChunkSpan>,
    pub(crate) metadata: Option<BTreeMap<String, String>>,
    pub(crate) kinds: HashMap<u16, Kind>,
    pub(crate) channels: Vec<(u16, String, String)>,
    pub(crate) frames: u64,
    pub(crate) valid_bytes: u64,
    pub(crate) stopped_because: String,
}

/// Reads records from the start of the file and keeps every complete, intact chunk, stopping at
/// the first record that is cut off or damaged.
pub(crate) fn scan(path: &Path, file: File, file_len: u64) -> Result<Scan, EpisodeError> {
    let mut r = BufReader::with_capacity(256 * 1024, file);
    let mut out = Scan {
        chunks: Vec::new(),
        metadata: None,
        kinds: HashMap::new(),
        channels: Vec::new(),
        frames: 0,
        valid_bytes: MAGIC.len() as u64,
        stopped_because: String::new(),
    };
    let mut schemas: HashMap<u16, String> = HashMap::new();
    let mut pos = MAGIC.len() as u64;
    r.seek(SeekFrom::Start(pos))
        .map_err(|e| EpisodeError::io(path, "cannot seek", e))?;
    let mut frames = 0u64;
    loop {
        if pos + RECORD_HEADER > file_len {
            out.stopped_because = if pos == file_len {
                "end of file".into()
            } else {
                format!("record at byte {pos} cut off")
            };
            break;
        }
        let mut head = [0u8; RECORD_HEADER as usize];
        r.read_exact(&mut head)
            .map_err(|e| EpisodeError::io(path, "cannot read", e))?;
        let opcode = head[0];
        let len = u64::from_le_bytes(head[1..9].try_into().unwrap_or([0; 8]));
        let end = pos + RECORD_HEADER;
        if len > file_len - end {
            out.stopped_because = format!(
                "record at byte {pos} cut off (needs {len} bytes, {} left)",
                file_len - end
            );
            break;
        }
        if opcode == op::DATA_END || opcode == op::FOOTER {
            out.stopped_because = "end of data section".into();
            break;
        }
        let mut body = vec![0u8; len as usize];
        r.read_exact(&mut body)
            .map_err(|e| EpisodeError::io(path, "cannot read", e))?;
        match opcode {
            op::CHUNK => {
                // Learn the chunk's channels and count its frames; a damaged chunk ends the scan.
                let records = mcap::parse_record(op::CHUNK, &body).and_then(|rec| match rec {
                    Record::Chunk { header, data } => mcap::read::ChunkReader::new(header, &data)?
                        .collect::<Result<Vec<_>, _>>()
                        .map(|v| v.into_iter().map(|r| r.into_owned()).collect::<Vec<_>>()),
                    _ => Ok(Vec::new()),
                });
                let records = match records {
                    Ok(records) => records,
                    Err(e) => {
                        out.stopped_because = format!("chunk at byte {pos} damaged: {e}");
                        break;
                    }
                };
                for rec in records {
                    match rec {
                        Record::Schema { header, .. } => {
                            schemas.insert(header.id, header.name);
                        }
                        Record::Channel(c) => {
                            let kind = Kind::of_topic(&c.topic);
                            out.kinds.insert(c.id, kind);
                            let schema = schemas.get(&c.schema_id).cloned().unwrap_or_default();
                            out.channels.push((c.id, c.topic.clone(), schema));
                        }
                        Record::Message { header, .. }
                            if out.kinds.get(&header.channel_id) == Some(&Kind::Frame) =>
                        {
                            frames += 1;
                        }
                        _ => {}
                    }
                }
                out.chunks.push(ChunkSpan {
                    offset: pos,
                    length: RECORD_HEADER + len,
                });
            }
            op::METADATA => match parse_metadata(path, pos, &body) {
                Ok(Some(m)) => out.metadata = Some(m),
                Ok(None) => {}
                Err(e) => {
                    out.stopped_because = e.to_string();
                    break;
                }
            },
            _ => {}
        }
        pos = end + len;
        out.valid_bytes = pos;
    }
    out.frames = frames;
    Ok(out)
}
