//! RTDE client (TCP 30004, protocol v2): version negotiation, recipes, start / pause and data
//! packages both ways. Setup failures name the variables the controller refused.

use std::io::{Read, Write};
use std::net::{SocketAddr, TcpStream, ToSocketAddrs};
use std::time::Duration;

use super::fields::{FieldType, Value};
use super::protocol::{Direction, MessageLevel, Packet, ProtocolError, pack, unpack};

/// Why an RTDE call failed. Every message names the endpoint and what was refused.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RtdeError {
    #[error("RTDE {endpoint}: cannot connect: {reason}")]
    Connect { endpoint: String, reason: String },
    #[error("RTDE {endpoint}: {source}")]
    Protocol {
        endpoint: String,
        source: ProtocolError,
    },
    #[error("RTDE {endpoint}: controller refused protocol version {version}")]
    VersionRefused { endpoint: String, version: u16 },
    #[error("RTDE {endpoint}: controller has no {direction} variable(s) {names:?} (NOT_FOUND)")]
    NotFound {
        endpoint: String,
        direction: &'static str,
        names: Vec<String>,
    },
    #[error("RTDE {endpoint}: input variable(s) {names:?} are IN_USE by another client")]
    InUse {
        endpoint: String,
        names: Vec<String>,
    },
    #[error("RTDE {endpoint}: unexpected reply {got} to {request}")]
    Unexpected {
        endpoint: String,
        request: &'static str,
        got: String,
    },
    #[error("RTDE {endpoint}: {what} refused by the controller")]
    Refused {
        endpoint: String,
        what: &'static str,
    },
    #[error("RTDE {endpoint}: data package for unknown recipe id {recipe_id}")]
    UnknownRecipe { endpoint: String, recipe_id: u8 },
    #[error("RTDE {endpoint}: value for {name} is {got}, the recipe says {expected}")]
    WrongType {
        endpoint: String,
        name: String,
        got: FieldType,
        expected: FieldType,
    },
}

/// The controller's software version.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ControllerVersion {
    pub major: u32,
    pub minor: u32,
    pub bugfix: u32,
    pub build: u32,
}

/// A recipe the controller accepted: its id and the typed variables in order.
#[derive(Debug, Clone, PartialEq)]
pub struct Recipe {
    pub id: u8,
    pub names: Vec<String>,
    pub types: Vec<FieldType>,
}

impl Recipe {
    /// Index of a variable in this recipe.
    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.names.iter().position(|n| n == name)
    }
}

/// One output data package, decoded by the output recipe.
#[derive(Debug, Clone, PartialEq)]
pub struct DataPackage {
    pub values: Vec<Value>,
}

/// What the controller sent after START.
#[derive(Debug, Clone, PartialEq)]
pub enum RtdeEvent {
    Data(DataPackage),
    Text {
        message: String,
        source: String,
        level: MessageLevel,
    },
}

/// A connected RTDE client.
#[derive(Debug)]
pub struct RtdeClient {
    endpoint: String,
    writer: TcpStream,
    reader: TcpStream,
    /// Bytes read and not yet a whole packet: a read timeout in the middle of a packet keeps
    /// them, so the framing survives a slow controller (at most one packet, 64 KiB, plus a read).
    pending: Vec<u8>,
    output: Option<Recipe>,
    inputs: Vec<Recipe>,
}

impl RtdeClient {
    /// Connects (TCP_NODELAY) with a connect and read timeout.
    pub fn connect(addr: impl ToSocketAddrs, timeout: Duration) -> Result<Self, RtdeError> {
        let addrs: Vec<SocketAddr> = addr
            .to_socket_addrs()
            .map_err(|e| RtdeError::Connect {
                endpoint: "?".into(),
                reason: e.to_string(),
            })?
            .collect();
        let first = addrs.first().copied().ok_or(RtdeError::Connect {
            endpoint: "?".into(),
            reason: "address resolves to nothing".into(),
        })?;
        let endpoint = first.to_string();
        let conn_err = |e: std::io::Error| RtdeError::Connect {
            endpoint: endpoint.clone(),
            reason: e.to_string(),
        };
        let stream = TcpStream::connect_timeout(&first, timeout).map_err(conn_err)?;
        stream.set_nodelay(true).map_err(conn_err)?;
        stream.set_read_timeout(Some(timeout)).map_err(conn_err)?;
        let reader = stream.try_clone().map_err(conn_err)?;
        Ok(Self {
            endpoint,
            writer: stream,
            reader,
            pending: Vec::new(),
            output: None,
            inputs: Vec::new(),
        })
    }

    /// `host:port` of the controller.
    pub fn endpoint(&self) -> &str {
        &self.endpoint
    }

    /// Changes the read timeout (how long `receive` waits).
    pub fn set_read_timeout(&self, timeout: Duration) -> Result<(), RtdeError> {
        self.writer
            .set_read_timeout(Some(timeout))
            .map_err(|e| self.perr(ProtocolError::Io(e.to_string())))
    }

    fn perr(&self, source: ProtocolError) -> RtdeError {
        RtdeError::Protocol {
            endpoint: self.endpoint.clone(),
            source,
        }
    }

    fn send(&mut self, p: &Packet) -> Result<(), RtdeError> {
        let bytes = p.encode().map_err(|e| self.perr(e))?;
        self.writer
            .write_all(&bytes)
            .map_err(|e| self.perr(ProtocolError::Io(e.to_string())))
    }

    /// The next whole packet. A timeout returns `TimedOut` and keeps what was read of a packet
    /// for the next call.
    fn read(&mut self) -> Result<(Packet, u8), RtdeError> {
        let mut chunk = [0u8; 4096];
        loop {
            if let Some((p, ty, used)) =
                Packet::parse(Direction::FromController, &self.pending).map_err(|e| self.perr(e))?
            {
                self.pending.drain(..used);
                return Ok((p, ty));
            }
            match self.reader.read(&mut chunk) {
                Ok(0) => return Err(self.perr(ProtocolError::Truncated)),
                Ok(n) => self.pending.extend_from_slice(&chunk[..n]),
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e)
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                    ) =>
                {
                    return Err(self.perr(ProtocolError::TimedOut));
                }
                Err(e) => return Err(self.perr(ProtocolError::Io(e.to_string()))),
            }
        }
    }

    /// Reads the reply to a request, skipping text messages (logged into `skipped`).
    fn reply(&mut self, request: &'static str, want: u8) -> Result<Packet, RtdeError> {
        loop {
            let (p, ty) = self.read()?;
            match p {
                Packet::TextMessage { .. } => continue,
                Packet::Data { .. } if want != b'U' => continue,
                p if ty == want => return Ok(p),
                p => {
                    return Err(RtdeError::Unexpected {
                        endpoint: self.endpoint.clone(),
                        request,
                        got: format!("{:?} ({})", ty as char, short(&p)),
                    });
                }
            }
        }
    }

    /// Negotiates protocol version 2.
    pub fn negotiate_protocol_version(&mut self) -> Result<(), RtdeError> {
        self.send(&Packet::RequestProtocolVersion(2))?;
        match self.reply("request protocol version", b'V')? {
            Packet::ProtocolVersionAccepted(true) => Ok(()),
            _ => Err(RtdeError::VersionRefused {
                endpoint: self.endpoint.clone(),
                version: 2,
            }),
        }
    }

    /// Asks the controller for its software version.
    pub fn controller_version(&mut self) -> Result<ControllerVersion, RtdeError> {
        self.send(&Packet::GetControllerVersion)?;
        match self.reply("get controller version", b'v')? {
            Packet::ControllerVersion {
                major,
                minor,
                bugfix,
                build,
            } => Ok(ControllerVersion {
                major,
                minor,
                bugfix,
                build,
            }),
            p => Err(self.unexpected("get controller version", &p)),
        }
    }

    fn unexpected(&self, request: &'static str, p: &Packet) -> RtdeError {
        RtdeError::Unexpected {
            endpoint: self.endpoint.clone(),
            request,
            got: short(p),
        }
    }

    fn check_types(
        &self,
        direction: &'static str,
        names: &[String],
        types: &[String],
    ) -> Result<Vec<FieldType>, RtdeError> {
        let pick = |tag: &str| -> Vec<String> {
            names
                .iter()
                .zip(types)
                .filter(|(_, t)| t.as_str() == tag)
                .map(|(n, _)| n.clone())
                .collect()
        };
        let in_use = pick("IN_USE");
        if !in_use.is_empty() {
            return Err(RtdeError::InUse {
                endpoint: self.endpoint.clone(),
                names: in_use,
            });
        }
        let mut missing = pick("NOT_FOUND");
        if types.len() != names.len() {
            missing.extend(names.iter().skip(types.len()).cloned());
        }
        let parsed: Vec<Option<FieldType>> =
            types.iter().map(|t| FieldType::from_name(t)).collect();
        for (n, t) in names.iter().zip(&parsed) {
            if t.is_none() && !missing.contains(n) {
                missing.push(n.clone());
            }
        }
        if !missing.is_empty() {
            return Err(RtdeError::NotFound {
                endpoint: self.endpoint.clone(),
                direction,
                names: missing,
            });
        }
        Ok(parsed.into_iter().flatten().collect())
    }

    /// Sets up the output recipe at `frequency` Hz (≤ 500 on e-Series).
    pub fn setup_outputs(&mut self, names: &[&str], frequency: f64) -> Result<Recipe, RtdeError> {
        let names: Vec<String> = names.iter().map(|s| s.to_string()).collect();
        self.send(&Packet::SetupOutputs {
            frequency,
            names: names.clone(),
        })?;
        let Packet::SetupReply { recipe_id, types } = self.reply("setup outputs", b'O')? else {
            return Err(self.unexpected("setup outputs", &Packet::Start));
        };
        let types = self.check_types("output", &names, &types)?;
        let recipe = Recipe {
            id: recipe_id,
            names,
            types,
        };
        self.output = Some(recipe.clone());
        Ok(recipe)
    }

    /// Sets up an input recipe.
    pub fn setup_inputs(&mut self, names: &[&str]) -> Result<Recipe, RtdeError> {
        let names: Vec<String> = names.iter().map(|s| s.to_string()).collect();
        self.send(&Packet::SetupInputs {
            names: names.clone(),
        })?;
        let Packet::SetupReply { recipe_id, types } = self.reply("setup inputs", b'I')? else {
            return Err(self.unexpected("setup inputs", &Packet::Start));
        };
        let types = self.check_types("input", &names, &types)?;
        if recipe_id == 0 {
            return Err(RtdeError::Refused {
                endpoint: self.endpoint.clone(),
                what: "input recipe (id 0)",
            });
        }
        let recipe = Recipe {
            id: recipe_id,
            names,
            types,
        };
        self.inputs.push(recipe.clone());
        Ok(recipe)
    }

    /// Starts data synchronisation.
    pub fn start(&mut self) -> Result<(), RtdeError> {
        self.send(&Packet::Start)?;
        match self.reply("start", b'S')? {
            Packet::Accepted(true) => Ok(()),
            _ => Err(RtdeError::Refused {
                endpoint: self.endpoint.clone(),
                what: "start",
            }),
        }
    }

    /// Pauses data synchronisation.
    pub fn pause(&mut self) -> Result<(), RtdeError> {
        self.send(&Packet::Pause)?;
        match self.reply("pause", b'P')? {
            Packet::Accepted(true) => Ok(()),
            _ => Err(RtdeError::Refused {
                endpoint: self.endpoint.clone(),
                what: "pause",
            }),
        }
    }

    /// Sends input values for a recipe (in recipe order, types checked).
    pub fn send_inputs(&mut self, recipe: &Recipe, values: &[Value]) -> Result<(), RtdeError> {
        for ((name, ty), v) in recipe.names.iter().zip(&recipe.types).zip(values) {
            if v.field_type() != *ty {
                return Err(RtdeError::WrongType {
                    endpoint: self.endpoint.clone(),
                    name: name.clone(),
                    got: v.field_type(),
                    expected: *ty,
                });
            }
        }
        if values.len() != recipe.types.len() {
            return Err(RtdeError::Unexpected {
                endpoint: self.endpoint.clone(),
                request: "send inputs",
                got: format!("{} values for {} fields", values.len(), recipe.types.len()),
            });
        }
        self.send(&Packet::Data {
            recipe_id: recipe.id,
            payload: pack(values),
        })
    }

    /// Receives the next data package or text message (after START).
    pub fn receive(&mut self) -> Result<RtdeEvent, RtdeError> {
        let (p, _) = self.read()?;
        match p {
            Packet::Data { recipe_id, payload } => {
                let Some(out) = self.output.as_ref().filter(|r| r.id == recipe_id) else {
                    return Err(RtdeError::UnknownRecipe {
                        endpoint: self.endpoint.clone(),
                        recipe_id,
                    });
                };
                let values = unpack(&out.types, &payload).map_err(|e| self.perr(e))?;
                Ok(RtdeEvent::Data(DataPackage { values }))
            }
            Packet::TextMessage {
                message,
                source,
                level,
            } => Ok(RtdeEvent::Text {
                message,
                source,
                level,
            }),
            p => Err(self.unexpected("receive", &p)),
        }
    }

    /// Closes the connection (both directions).
    pub fn close(&self) {
        let _ = self.writer.shutdown(std::net::Shutdown::Both);
    }
}

fn short(p: &Packet) -> String {
    let s = format!("{p:?}");
    s.chars().take(80).collect()
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use std::net::TcpListener;

    fn text(message: &str) -> Vec<u8> {
        Packet::TextMessage {
            message: message.into(),
            source: "test".into(),
            level: MessageLevel::Info,
        }
        .encode()
        .unwrap()
    }

    fn is_timeout(e: &RtdeError) -> bool {
        matches!(
            e,
            RtdeError::Protocol {
                source: ProtocolError::TimedOut,
                ..
            }
        )
    }

    /// A packet split in two with a 150 ms pause, read with a 50 ms timeout: the timeouts are
    /// reported, the first half is kept, and the packet and the one after it arrive whole.
    #[test]
    fn an_rtde_packet_split_with_a_150_ms_pause_keeps_its_first_bytes() {
        let listener = TcpListener::bind("127.0.0.1:0").unwrap();
        let addr = listener.local_addr().unwrap();
        let (first, second) = (text("split in two"), text("the next one"));
        let server = std::thread::spawn(move || {
            let (mut s, _) = listener.accept().unwrap();
            s.write_all(&first[..5]).unwrap();
            std::thread::sleep(Duration::from_millis(150));
            s.write_all(&first[5..]).unwrap();
            s.write_all(&second).unwrap();
            // Keep the connection open until the client has read both.
            let mut buf = [0u8; 1];
            let _ = s.read(&mut buf);
        });
        let mut c = RtdeClient::connect(addr, Duration::from_secs(2)).unwrap();
        c.set_read_timeout(Duration::from_millis(50)).unwrap();
        let mut timeouts = 0;
        let got = loop {
            match c.receive() {
                Ok(ev) => break ev,
                Err(e) if is_timeout(&e) && timeouts < 100 => timeouts += 1,
                Err(e) => panic!("{e}"),
            }
        };
        assert!(timeouts >= 1, "the pause was seen as a timeout");
        assert!(
            matches!(&got, RtdeEvent::Text { message, .. } if message == "split in two"),
            "{got:?}"
        );
        let next = c.receive().unwrap();
        assert!(
            matches!(&next, RtdeEvent::Text { message, .. } if message == "the next one"),
            "{next:?}"
        );
        c.close();
        server.join().unwrap();
    }
}
