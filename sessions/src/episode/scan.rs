//! Low-level record access: reading one record at an offset, decoding a chunk's messages, and the
//! linear scan that recovers a file without a summary: every intact chunk, skipping damaged ones
//! (docs/FORMATS.md, "Recovery").

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::{BufReader, Read, Seek, SeekFrom};
use std::path::Path;

use mcap::records::{Record, op};
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};

use super::codec;
use super::{
    EpisodeError, EventRecord, METADATA_NAME, StepRecord, TOPIC_EVENTS, TOPIC_FRAME, TOPIC_RGB,
    TOPIC_TARGET_POINTS, TOPIC_TCP,
};

pub(crate) const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";
const RECORD_HEADER: u64 = 9;
/// The largest record read into memory (a chunk of camera images is a few MiB): a length field
/// or an index entry above it is refused, never allocated.
pub(crate) const MAX_RECORD_BYTES: u64 = 256 << 20;
/// The largest `sadp.episode` record looked for while resynchronising.
const MAX_METADATA_BYTES: u64 = 1 << 20;
/// The smallest chunk record body (its fixed header fields and an empty compression name).
const MIN_CHUNK_BODY: u64 = 8 + 8 + 8 + 4 + 4 + 8;

/// Where a chunk record lies in the file (offset of its opcode, total length with prefix).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct ChunkSpan {
    pub(crate) offset: u64,
    pub(crate) length: u64,
    /// Damaged bytes come right before this chunk (a recovered file): a step whose points or
    /// pose were in them is dropped, not an error.
    pub(crate) after_gap: bool,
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
    if length > MAX_RECORD_BYTES {
        return Err(EpisodeError::corrupt(
            path,
            format!(
                "record at byte {offset} claims {length} bytes (more than the {MAX_RECORD_BYTES} a record may hold)"
            ),
        ));
    }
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
    /// A recovered file with damaged parts: messages on channels defined in a skipped chunk are
    /// dropped instead of refused.
    lenient: bool,
    /// Right after a skipped chunk: frames whose points or pose were lost are dropped.
    after_gap: bool,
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
            lenient: false,
            after_gap: false,
        }
    }

    /// For a recovered file that skipped damaged chunks.
    pub(crate) fn lenient(mut self, lenient: bool) -> Self {
        self.lenient = lenient;
        self
    }

    /// Damaged bytes were skipped before the next chunk: forget the half-assembled step.
    pub(crate) fn gap(&mut self) {
        self.points = None;
        self.tcp = None;
        self.rgb = None;
        self.after_gap = true;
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
        for record in chunk_records(body).map_err(bad)? {
            match record {
                Record::Channel(c) => {
                    self.kinds.insert(c.id, Kind::of_topic(&c.topic));
                }
                Record::Message { header, data } => {
                    let kind = match self.kinds.get(&header.channel_id) {
                        Some(kind) => *kind,
                        None if self.lenient => continue,
                        None => {
                            return Err(bad(format!(
                                "message on unknown channel {}",
                                header.channel_id
                            )));
                        }
                    };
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
                if self.after_gap && (self.points.is_none() || self.tcp.is_none()) {
                    // Its points or pose were in the damaged bytes: the step is lost.
                    self.rgb = None;
                    return Ok(());
                }
                self.after_gap = false;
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

/// Refuses a chunk whose header promises more data than a record may hold (before anything is
/// allocated for it).
fn check_chunk_size(header: &mcap::records::ChunkHeader) -> Result<(), String> {
    if header.uncompressed_size > MAX_RECORD_BYTES || header.compressed_size > MAX_RECORD_BYTES {
        return Err(format!(
            "claims {} bytes uncompressed ({} compressed), more than the {MAX_RECORD_BYTES} a chunk may hold",
            header.uncompressed_size, header.compressed_size
        ));
    }
    Ok(())
}

/// Decodes every record of a chunk. The whole chunk is decompressed (at most its checked size)
/// and its CRC verified before any inner record is parsed, and inner records are limited to
/// [`MAX_RECORD_BYTES`]: damaged data never becomes a length that is allocated.
fn chunk_records(body: &[u8]) -> Result<Vec<Record<'static>>, String> {
    match mcap::parse_record(op::CHUNK, body) {
        Ok(Record::Chunk { header, .. }) => check_chunk_size(&header)?,
        Ok(_) => return Err("not a chunk record".into()),
        Err(e) => return Err(e.to_string()),
    }
    let mut input = Vec::with_capacity(body.len() + RECORD_HEADER as usize);
    input.push(op::CHUNK);
    input.extend_from_slice(&(body.len() as u64).to_le_bytes());
    input.extend_from_slice(body);
    let mut reader = LinearReader::new_with_options(
        LinearReaderOptions::default()
            .with_skip_start_magic(true)
            .with_skip_end_magic(true)
            .with_prevalidate_chunk_crcs(true)
            .with_record_length_limit(MAX_RECORD_BYTES as usize),
    );
    let mut fed = 0;
    let mut out = Vec::new();
    while let Some(event) = reader.next_event() {
        match event.map_err(|e| e.to_string())? {
            LinearReadEvent::ReadRequest(n) => {
                let k = n.min(input.len() - fed);
                reader.insert(k).copy_from_slice(&input[fed..fed + k]);
                reader.notify_read(k);
                fed += k;
            }
            LinearReadEvent::Record { opcode, data } => out.push(
                mcap::parse_record(opcode, data)
                    .map_err(|e| e.to_string())?
                    .into_owned(),
            ),
        }
    }
    Ok(out)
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
    /// Each damaged region that was skipped, in one line.
    pub(crate) skipped: Vec<String>,
}

/// Where the scan stands between two chunks: the half-assembled step, as the [`Assembler`]
/// counts it (a frame counts when its points and pose came before it).
#[derive(Default)]
struct FrameCount {
    points: bool,
    tcp: bool,
    after_gap: bool,
    frames: u64,
}

impl FrameCount {
    fn gap(&mut self) {
        *self = Self {
            after_gap: true,
            frames: self.frames,
            ..Self::default()
        };
    }

    fn message(&mut self, kind: Option<Kind>) {
        match kind {
            Some(Kind::Points) => self.points = true,
            Some(Kind::Tcp) => self.tcp = true,
            Some(Kind::Frame) => {
                let complete = self.points && self.tcp;
                if complete || !self.after_gap {
                    // (An incomplete frame outside a gap is counted so that reading it fails.)
                    self.frames += 1;
                    self.after_gap = false;
                }
                self.points = false;
                self.tcp = false;
            }
            _ => {}
        }
    }
}

/// Reads records from the start of the file and keeps every intact chunk. Like `mcap recover`,
/// a chunk whose CRC or compression is damaged is skipped; where the framing itself is lost (a
/// damaged length or opcode, or bytes cut off in the middle), the scan looks for the next intact
/// chunk (its CRC checked) or `sadp.episode` record and carries on from there. The scan ends at
/// the data end record or at a cut-off tail that holds no intact chunk.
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
        skipped: Vec::new(),
    };
    let mut schemas: HashMap<u16, String> = HashMap::new();
    let mut count = FrameCount::default();
    let mut gap = false;
    let mut pos = MAGIC.len() as u64;
    r.seek(SeekFrom::Start(pos))
        .map_err(|e| EpisodeError::io(path, "cannot seek", e))?;
    loop {
        let damage = match next_record(&mut r, path, pos, file_len)? {
            Next::End(why) => {
                out.stopped_because = why;
                break;
            }
            Next::Damaged(why) => why,
            Next::Record(opcode, body) => {
                let end = pos + RECORD_HEADER + body.len() as u64;
                let damage = match opcode {
                    op::CHUNK => match chunk_records(&body) {
                        Ok(records) => {
                            for rec in records {
                                match rec {
                                    Record::Schema { header, .. } => {
                                        schemas.insert(header.id, header.name);
                                    }
                                    Record::Channel(c) => {
                                        out.kinds.insert(c.id, Kind::of_topic(&c.topic));
                                        let schema =
                                            schemas.get(&c.schema_id).cloned().unwrap_or_default();
                                        out.channels.push((c.id, c.topic.clone(), schema));
                                    }
                                    Record::Message { header, .. } => {
                                        count.message(out.kinds.get(&header.channel_id).copied());
                                    }
                                    _ => {}
                                }
                            }
                            out.chunks.push(ChunkSpan {
                                offset: pos,
                                length: end - pos,
                                after_gap: gap,
                            });
                            gap = false;
                            None
                        }
                        Err(e) => Some(format!("chunk at byte {pos} damaged ({e})")),
                    },
                    op::METADATA => match parse_metadata(path, pos, &body) {
                        Ok(Some(m)) => {
                            out.metadata = Some(m);
                            None
                        }
                        Ok(None) => None,
                        Err(e) => Some(e.to_string()),
                    },
                    _ => None,
                };
                match damage {
                    None => {
                        pos = end;
                        out.valid_bytes = pos;
                        continue;
                    }
                    Some(why) => why,
                }
            }
        };
        // The framing cannot be trusted past damage: look for the next intact record.
        match resync(&mut r, path, pos + 1, file_len)? {
            Some(next) => {
                out.skipped.push(format!(
                    "{damage}: bytes {pos}..{next} skipped, resumed at the next intact record"
                ));
                count.gap();
                gap = true;
                pos = next;
                r.seek(SeekFrom::Start(pos))
                    .map_err(|e| EpisodeError::io(path, "cannot seek", e))?;
            }
            None => {
                out.stopped_because = damage;
                break;
            }
        }
    }
    out.frames = count.frames;
    Ok(out)
}

enum Next {
    /// The data section ended (end of file, data end or footer record).
    End(String),
    /// The record at this position is cut off or not a record.
    Damaged(String),
    Record(u8, Vec<u8>),
}

/// Reads the record at `pos` (the reader stands there).
fn next_record(
    r: &mut BufReader<File>,
    path: &Path,
    pos: u64,
    file_len: u64,
) -> Result<Next, EpisodeError> {
    if pos == file_len {
        return Ok(Next::End("end of file".into()));
    }
    if pos + RECORD_HEADER > file_len {
        return Ok(Next::Damaged(format!("record at byte {pos} cut off")));
    }
    let mut head = [0u8; RECORD_HEADER as usize];
    r.read_exact(&mut head)
        .map_err(|e| EpisodeError::io(path, "cannot read", e))?;
    let opcode = head[0];
    let len = u64::from_le_bytes(head[1..9].try_into().unwrap_or([0; 8]));
    let left = file_len - pos - RECORD_HEADER;
    if opcode == op::DATA_END || opcode == op::FOOTER {
        return Ok(Next::End("end of data section".into()));
    }
    if !(op::HEADER..=op::DATA_END).contains(&opcode) {
        return Ok(Next::Damaged(format!(
            "byte {pos} is not a record (opcode {opcode:#04x})"
        )));
    }
    if len > left {
        return Ok(Next::Damaged(format!(
            "record at byte {pos} cut off (needs {len} bytes, {left} left)"
        )));
    }
    if len > MAX_RECORD_BYTES {
        return Ok(Next::Damaged(format!(
            "record at byte {pos} claims {len} bytes (more than {MAX_RECORD_BYTES})"
        )));
    }
    let mut body = vec![0u8; len as usize];
    r.read_exact(&mut body)
        .map_err(|e| EpisodeError::io(path, "cannot read", e))?;
    Ok(Next::Record(opcode, body))
}

/// The offset of the first intact chunk (CRC checked) or `sadp.episode` record at or after
/// `from`, if any. Candidates are rare (an opcode byte followed by a length that fits the file
/// and, for a chunk, matches its own header), so the search costs about one read of the rest.
fn resync(
    r: &mut BufReader<File>,
    path: &Path,
    from: u64,
    file_len: u64,
) -> Result<Option<u64>, EpisodeError> {
    const WINDOW: usize = 1 << 20;
    let header = RECORD_HEADER as usize;
    let mut buf = vec![0u8; WINDOW];
    let mut start = from;
    while start + RECORD_HEADER <= file_len {
        let n = usize::try_from(file_len - start).map_or(WINDOW, |left| left.min(WINDOW));
        read_at(r, path, start, &mut buf[..n])?;
        for i in 0..=(n - header) {
            let opcode = buf[i];
            if opcode != op::CHUNK && opcode != op::METADATA {
                continue;
            }
            let at = start + i as u64;
            let len = u64::from_le_bytes(buf[i + 1..i + header].try_into().unwrap_or([0; 8]));
            let most = if opcode == op::CHUNK {
                MAX_RECORD_BYTES
            } else {
                MAX_METADATA_BYTES
            };
            if len > (file_len - at - RECORD_HEADER).min(most) {
                continue;
            }
            if intact(r, path, at, opcode, len)? {
                return Ok(Some(at));
            }
        }
        if n < WINDOW {
            break;
        }
        start += (n - header + 1) as u64;
    }
    Ok(None)
}

/// Whether a record at `at` with this opcode and length is an intact chunk or `sadp.episode`.
fn intact(
    r: &mut BufReader<File>,
    path: &Path,
    at: u64,
    opcode: u8,
    len: u64,
) -> Result<bool, EpisodeError> {
    if opcode == op::CHUNK {
        if len < MIN_CHUNK_BODY {
            return Ok(false);
        }
        // The chunk's own header must account for exactly `len` bytes before reading them.
        // start time, end time, uncompressed size (u64 each), CRC (u32), compression name
        // length (u32), the name, compressed size (u64), the data.
        let mut fixed = [0u8; 32];
        read_at(r, path, at + RECORD_HEADER, &mut fixed)?;
        let name_len = u64::from(u32::from_le_bytes(
            fixed[28..32].try_into().unwrap_or([0; 4]),
        ));
        if name_len > 16 || MIN_CHUNK_BODY + name_len > len {
            return Ok(false);
        }
        let mut size = [0u8; 8];
        read_at(r, path, at + RECORD_HEADER + 32 + name_len, &mut size)?;
        let compressed = u64::from_le_bytes(size);
        if MIN_CHUNK_BODY
            .checked_add(name_len)
            .and_then(|v| v.checked_add(compressed))
            != Some(len)
        {
            return Ok(false);
        }
    }
    let mut body = vec![0u8; len as usize];
    read_at(r, path, at + RECORD_HEADER, &mut body)?;
    Ok(match opcode {
        op::CHUNK => chunk_records(&body).is_ok(),
        _ => matches!(parse_metadata(path, at, &body), Ok(Some(_))),
    })
}

fn read_at(
    r: &mut BufReader<File>,
    path: &Path,
    at: u64,
    buf: &mut [u8],
) -> Result<(), EpisodeError> {
    r.seek(SeekFrom::Start(at))
        .and_then(|_| r.read_exact(buf))
        .map_err(|e| EpisodeError::io(path, "cannot read", e))
}
