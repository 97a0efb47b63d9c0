//! RTDE packets (protocol v2): framing, encoding and a parser that never panics on bad input.
//!
//! Header: `uint16 size` (including the 3 header bytes), `uint8 type`, big-endian. Which body a
//! type carries depends on the direction (a request to the controller or its reply).

use std::io::Read;

use super::fields::{FieldType, Value};

pub(crate) const TYPE_REQUEST_PROTOCOL_VERSION: u8 = b'V';
pub(crate) const TYPE_GET_URCONTROL_VERSION: u8 = b'v';
pub(crate) const TYPE_TEXT_MESSAGE: u8 = b'M';
pub(crate) const TYPE_DATA_PACKAGE: u8 = b'U';
pub const TYPE_SETUP_OUTPUTS: u8 = b'O';
pub const TYPE_SETUP_INPUTS: u8 = b'I';
pub(crate) const TYPE_START: u8 = b'S';
pub(crate) const TYPE_PAUSE: u8 = b'P';

/// Largest packet the header can describe.
pub const MAX_PACKET: usize = u16::MAX as usize;

/// Which way a packet travels; it decides how a body is read.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Direction {
    /// Client → controller (requests, input data).
    ToController,
    /// Controller → client (replies, output data, text messages).
    FromController,
}

/// Severity of a controller text message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MessageLevel {
    Exception,
    Error,
    Warning,
    Info,
}

impl MessageLevel {
    fn from_u8(v: u8) -> Self {
        match v {
            0 => Self::Exception,
            1 => Self::Error,
            2 => Self::Warning,
            _ => Self::Info,
        }
    }
    fn to_u8(self) -> u8 {
        match self {
            Self::Exception => 0,
            Self::Error => 1,
            Self::Warning => 2,
            Self::Info => 3,
        }
    }
}

/// One RTDE packet.
#[derive(Debug, Clone, PartialEq)]
pub enum Packet {
    /// `V` request: the protocol version the client wants.
    RequestProtocolVersion(u16),
    /// `V` reply: accepted or not.
    ProtocolVersionAccepted(bool),
    /// `v` request.
    GetControllerVersion,
    /// `v` reply.
    ControllerVersion {
        major: u32,
        minor: u32,
        bugfix: u32,
        build: u32,
    },
    /// `M` (v2 layout): message, source, level.
    TextMessage {
        message: String,
        source: String,
        level: MessageLevel,
    },
    /// `O` request: frequency and variable names.
    SetupOutputs { frequency: f64, names: Vec<String> },
    /// `I` request: variable names.
    SetupInputs { names: Vec<String> },
    /// `O` / `I` reply: recipe id and one type per name (`NOT_FOUND`, `IN_USE` verbatim).
    SetupReply { recipe_id: u8, types: Vec<String> },
    /// `S` request.
    Start,
    /// `P` request.
    Pause,
    /// `S` / `P` reply.
    Accepted(bool),
    /// `U`: recipe id and the packed fields.
    Data { recipe_id: u8, payload: Vec<u8> },
}

/// Why bytes are not a valid packet. Messages name the packet type and the size at fault.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ProtocolError {
    #[error("RTDE header size {0} is smaller than the 3-byte header")]
    BadSize(usize),
    #[error("unknown RTDE package type 0x{0:02x}")]
    UnknownType(u8),
    #[error("RTDE package '{ty}' body of {len} bytes is malformed: {reason}")]
    BadBody {
        ty: char,
        len: usize,
        reason: &'static str,
    },
    #[error("RTDE packet of {0} bytes exceeds the 65535-byte limit")]
    TooLarge(usize),
    #[error("connection closed mid-packet")]
    Truncated,
    #[error("no data within the read timeout")]
    TimedOut,
    #[error("socket error: {0}")]
    Io(String),
}

fn bad(ty: u8, len: usize, reason: &'static str) -> ProtocolError {
    ProtocolError::BadBody {
        ty: ty as char,
        len,
        reason,
    }
}

fn names_of(bytes: &[u8], ty: u8) -> Result<Vec<String>, ProtocolError> {
    let s = std::str::from_utf8(bytes).map_err(|_| bad(ty, bytes.len(), "names are not UTF-8"))?;
    // ur_rtde ends every name with a comma: tolerate empty trailing items.
    Ok(s.split(',')
        .map(str::trim)
        .filter(|n| !n.is_empty())
        .map(str::to_owned)
        .collect())
}

fn be_u32(b: &[u8], i: usize) -> u32 {
    let mut a = [0u8; 4];
    a.copy_from_slice(&b[i..i + 4]);
    u32::from_be_bytes(a)
}

impl Packet {
    fn type_byte(&self) -> u8 {
        match self {
            Self::RequestProtocolVersion(_) | Self::ProtocolVersionAccepted(_) => {
                TYPE_REQUEST_PROTOCOL_VERSION
            }
            Self::GetControllerVersion | Self::ControllerVersion { .. } => {
                TYPE_GET_URCONTROL_VERSION
            }
            Self::TextMessage { .. } => TYPE_TEXT_MESSAGE,
            Self::SetupOutputs { .. } => TYPE_SETUP_OUTPUTS,
            Self::SetupInputs { .. } => TYPE_SETUP_INPUTS,
            // A setup reply answers the request of the same type; encode_reply picks it.
            Self::SetupReply { .. } => TYPE_SETUP_OUTPUTS,
            Self::Start | Self::Accepted(_) => TYPE_START,
            Self::Pause => TYPE_PAUSE,
            Self::Data { .. } => TYPE_DATA_PACKAGE,
        }
    }

    /// Encodes the packet with its header. `reply_to` sets the type byte of a `SetupReply` or
    /// `Accepted` (which answer `O`/`I` and `S`/`P`).
    pub fn encode_as(&self, reply_to: Option<u8>) -> Result<Vec<u8>, ProtocolError> {
        let mut body = Vec::new();
        match self {
            Self::RequestProtocolVersion(v) => body.extend_from_slice(&v.to_be_bytes()),
            Self::ProtocolVersionAccepted(ok) | Self::Accepted(ok) => body.push(u8::from(*ok)),
            Self::GetControllerVersion | Self::Start | Self::Pause => {}
            Self::ControllerVersion {
                major,
                minor,
                bugfix,
                build,
            } => {
                for v in [major, minor, bugfix, build] {
                    body.extend_from_slice(&v.to_be_bytes());
                }
            }
            Self::TextMessage {
                message,
                source,
                level,
            } => {
                for s in [message, source] {
                    let bytes = &s.as_bytes()[..s.len().min(255)];
                    body.push(bytes.len() as u8);
                    body.extend_from_slice(bytes);
                }
                body.push(level.to_u8());
            }
            Self::SetupOutputs { frequency, names } => {
                body.extend_from_slice(&frequency.to_be_bytes());
                body.extend_from_slice(names.join(",").as_bytes());
            }
            Self::SetupInputs { names } => body.extend_from_slice(names.join(",").as_bytes()),
            Self::SetupReply { recipe_id, types } => {
                body.push(*recipe_id);
                body.extend_from_slice(types.join(",").as_bytes());
            }
            Self::Data { recipe_id, payload } => {
                body.push(*recipe_id);
                body.extend_from_slice(payload);
            }
        }
        let size = body.len() + 3;
        if size > MAX_PACKET {
            return Err(ProtocolError::TooLarge(size));
        }
        let mut out = Vec::with_capacity(size);
        out.extend_from_slice(&(size as u16).to_be_bytes());
        out.push(reply_to.unwrap_or_else(|| self.type_byte()));
        out.extend_from_slice(&body);
        Ok(out)
    }

    /// Encodes with the packet's own type byte.
    pub fn encode(&self) -> Result<Vec<u8>, ProtocolError> {
        self.encode_as(None)
    }

    /// Parses one body of type `ty` travelling in `dir`.
    pub fn parse_body(dir: Direction, ty: u8, body: &[u8]) -> Result<Packet, ProtocolError> {
        let len = body.len();
        let to = dir == Direction::ToController;
        Ok(match ty {
            TYPE_REQUEST_PROTOCOL_VERSION if to => match body {
                [a, b] => Packet::RequestProtocolVersion(u16::from_be_bytes([*a, *b])),
                _ => return Err(bad(ty, len, "expected a uint16 version")),
            },
            TYPE_REQUEST_PROTOCOL_VERSION => match body {
                [ok] => Packet::ProtocolVersionAccepted(*ok != 0),
                _ => return Err(bad(ty, len, "expected a uint8 accepted flag")),
            },
            TYPE_GET_URCONTROL_VERSION if to => {
                if !body.is_empty() {
                    return Err(bad(ty, len, "request carries no body"));
                }
                Packet::GetControllerVersion
            }
            TYPE_GET_URCONTROL_VERSION => {
                if len != 16 {
                    return Err(bad(ty, len, "expected 4 x uint32"));
                }
                Packet::ControllerVersion {
                    major: be_u32(body, 0),
                    minor: be_u32(body, 4),
                    bugfix: be_u32(body, 8),
                    build: be_u32(body, 12),
                }
            }
            TYPE_TEXT_MESSAGE => {
                let mlen = *body.first().ok_or(bad(ty, len, "empty text message"))? as usize;
                let message =
                    body.get(1..1 + mlen)
                        .ok_or(bad(ty, len, "message longer than body"))?;
                let slen = *body
                    .get(1 + mlen)
                    .ok_or(bad(ty, len, "missing source length"))?
                    as usize;
                let source = body.get(2 + mlen..2 + mlen + slen).ok_or(bad(
                    ty,
                    len,
                    "source longer than body",
                ))?;
                let level =
                    *body
                        .get(2 + mlen + slen)
                        .ok_or(bad(ty, len, "missing warning level"))?;
                Packet::TextMessage {
                    message: String::from_utf8_lossy(message).into_owned(),
                    source: String::from_utf8_lossy(source).into_owned(),
                    level: MessageLevel::from_u8(level),
                }
            }
            TYPE_SETUP_OUTPUTS if to => {
                let f = body
                    .get(..8)
                    .ok_or(bad(ty, len, "missing double frequency"))?;
                let mut a = [0u8; 8];
                a.copy_from_slice(f);
                Packet::SetupOutputs {
                    frequency: f64::from_be_bytes(a),
                    names: names_of(&body[8..], ty)?,
                }
            }
            TYPE_SETUP_INPUTS if to => Packet::SetupInputs {
                names: names_of(body, ty)?,
            },
            TYPE_SETUP_OUTPUTS | TYPE_SETUP_INPUTS => {
                let (&id, rest) = body
                    .split_first()
                    .ok_or(bad(ty, len, "missing recipe id"))?;
                Packet::SetupReply {
                    recipe_id: id,
                    types: names_of(rest, ty)?,
                }
            }
            TYPE_START | TYPE_PAUSE if to => {
                if !body.is_empty() {
                    return Err(bad(ty, len, "request carries no body"));
                }
                if ty == TYPE_START {
                    Packet::Start
                } else {
                    Packet::Pause
                }
            }
            TYPE_START | TYPE_PAUSE => match body {
                [ok] => Packet::Accepted(*ok != 0),
                _ => return Err(bad(ty, len, "expected a uint8 success flag")),
            },
            TYPE_DATA_PACKAGE => {
                let (&id, rest) = body
                    .split_first()
                    .ok_or(bad(ty, len, "missing recipe id"))?;
                Packet::Data {
                    recipe_id: id,
                    payload: rest.to_vec(),
                }
            }
            other => return Err(ProtocolError::UnknownType(other)),
        })
    }

    /// Parses one whole packet (header + body) from the front of `bytes`. Returns the packet,
    /// its type byte and the bytes it used, or `Ok(None)` if `bytes` holds less than a packet.
    pub fn parse(
        dir: Direction,
        bytes: &[u8],
    ) -> Result<Option<(Packet, u8, usize)>, ProtocolError> {
        if bytes.len() < 3 {
            return Ok(None);
        }
        let size = usize::from(u16::from_be_bytes([bytes[0], bytes[1]]));
        if size < 3 {
            return Err(ProtocolError::BadSize(size));
        }
        if bytes.len() < size {
            return Ok(None);
        }
        let ty = bytes[2];
        Ok(Some((
            Self::parse_body(dir, ty, &bytes[3..size])?,
            ty,
            size,
        )))
    }

    /// Reads exactly one packet from a stream. Returns its type byte too.
    pub fn read_from(dir: Direction, r: &mut impl Read) -> Result<(Packet, u8), ProtocolError> {
        let mut header = [0u8; 3];
        read_exact(r, &mut header)?;
        let size = usize::from(u16::from_be_bytes([header[0], header[1]]));
        if size < 3 {
            return Err(ProtocolError::BadSize(size));
        }
        let mut body = vec![0u8; size - 3];
        read_exact(r, &mut body)?;
        Ok((Self::parse_body(dir, header[2], &body)?, header[2]))
    }
}

fn read_exact(r: &mut impl Read, buf: &mut [u8]) -> Result<(), ProtocolError> {
    r.read_exact(buf).map_err(|e| match e.kind() {
        std::io::ErrorKind::UnexpectedEof => ProtocolError::Truncated,
        std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut => ProtocolError::TimedOut,
        _ => ProtocolError::Io(e.to_string()),
    })
}

/// Packs values in recipe order.
pub fn pack(values: &[Value]) -> Vec<u8> {
    let mut out = Vec::with_capacity(values.iter().map(|v| v.field_type().size()).sum());
    values.iter().for_each(|v| v.encode(&mut out));
    out
}

/// Unpacks a data payload by recipe types; errors when its size does not match exactly.
pub fn unpack(types: &[FieldType], payload: &[u8]) -> Result<Vec<Value>, ProtocolError> {
    let expected: usize = types.iter().map(|t| t.size()).sum();
    if payload.len() != expected {
        return Err(bad(
            TYPE_DATA_PACKAGE,
            payload.len() + 1,
            "payload size does not match the recipe",
        ));
    }
    let mut at = 0;
    let mut out = Vec::with_capacity(types.len());
    for t in types {
        let v = Value::decode(*t, &payload[at..]).ok_or(bad(
            TYPE_DATA_PACKAGE,
            payload.len() + 1,
            "payload shorter than the recipe",
        ))?;
        at += t.size();
        out.push(v);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn trailing_comma_names_are_tolerated() {
        let mut body = 500.0f64.to_be_bytes().to_vec();
        body.extend_from_slice(b"timestamp,actual_q,");
        let p = Packet::parse_body(Direction::ToController, b'O', &body).unwrap();
        assert_eq!(
            p,
            Packet::SetupOutputs {
                frequency: 500.0,
                names: vec!["timestamp".into(), "actual_q".into()]
            }
        );
    }

    #[test]
    fn wrong_size_and_unknown_type_are_errors() {
        assert_eq!(
            Packet::parse(Direction::FromController, &[0, 2, b'U']),
            Err(ProtocolError::BadSize(2))
        );
        assert_eq!(
            Packet::parse(Direction::FromController, &[0, 3, b'Q']),
            Err(ProtocolError::UnknownType(b'Q'))
        );
        let err = Packet::parse(Direction::FromController, &[0, 5, b'v', 0, 0]).unwrap_err();
        assert!(err.to_string().contains("'v'"), "{err}");
        assert_eq!(
            Packet::parse(Direction::FromController, &[0, 9, b'U']),
            Ok(None)
        );
    }

    #[test]
    fn data_round_trips_through_recipe_types() {
        let values = vec![
            Value::Double(41.5),
            Value::Vector6d([0.1; 6]),
            Value::Int32(-2),
        ];
        let payload = pack(&values);
        let types: Vec<_> = values.iter().map(|v| v.field_type()).collect();
        assert_eq!(unpack(&types, &payload).unwrap(), values);
        assert!(unpack(&types, &payload[1..]).is_err());
        let bytes = Packet::Data {
            recipe_id: 1,
            payload,
        }
        .encode()
        .unwrap();
        let (p, ty, used) = Packet::parse(Direction::ToController, &bytes)
            .unwrap()
            .unwrap();
        assert_eq!((ty, used), (b'U', bytes.len()));
        assert!(matches!(p, Packet::Data { recipe_id: 1, .. }));
    }
}
