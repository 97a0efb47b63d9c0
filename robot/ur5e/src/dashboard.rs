//! Dashboard client (TCP 29999): one line per command, one line per reply.

use std::io::{BufRead, BufReader, Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::time::Duration;

/// Why a dashboard call failed; names the endpoint and the command.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum DashboardError {
    #[error("dashboard {endpoint}: {command:?}: {reason}")]
    Io {
        endpoint: String,
        command: String,
        reason: String,
    },
    #[error("dashboard {endpoint}: {command:?} answered {reply:?}")]
    Refused {
        endpoint: String,
        command: String,
        reply: String,
    },
}

/// The longest reply line accepted (the controller's are under 200 bytes): a longer one is an
/// error and closes the connection, whatever the server sends.
pub(crate) const MAX_LINE: usize = 4096;

/// A connected dashboard client.
#[derive(Debug)]
pub struct DashboardClient {
    endpoint: String,
    writer: TcpStream,
    reader: BufReader<TcpStream>,
    welcome: String,
}

impl DashboardClient {
    /// Connects and reads the welcome line.
    pub fn connect(addr: SocketAddr, timeout: Duration) -> Result<Self, DashboardError> {
        let endpoint = addr.to_string();
        let io = |e: std::io::Error| DashboardError::Io {
            endpoint: endpoint.clone(),
            command: "connect".into(),
            reason: e.to_string(),
        };
        let stream = TcpStream::connect_timeout(&addr, timeout).map_err(io)?;
        stream.set_read_timeout(Some(timeout)).map_err(io)?;
        stream.set_nodelay(true).map_err(io)?;
        let reader = BufReader::new(stream.try_clone().map_err(io)?);
        let mut c = Self {
            endpoint: endpoint.clone(),
            writer: stream,
            reader,
            welcome: String::new(),
        };
        c.welcome = c.read_line("connect")?;
        Ok(c)
    }

    /// The server's welcome line.
    pub fn welcome(&self) -> &str {
        &self.welcome
    }

    fn read_line(&mut self, command: &str) -> Result<String, DashboardError> {
        let mut line = String::new();
        let limit = MAX_LINE as u64 + 1;
        match self.reader.by_ref().take(limit).read_line(&mut line) {
            Ok(0) => Err(DashboardError::Io {
                endpoint: self.endpoint.clone(),
                command: command.into(),
                reason: "connection closed".into(),
            }),
            Ok(n) if n > MAX_LINE && !line.ends_with('\n') => {
                // The rest of the line is still on the wire: this connection is unusable.
                let _ = self.writer.shutdown(std::net::Shutdown::Both);
                Err(DashboardError::Io {
                    endpoint: self.endpoint.clone(),
                    command: command.into(),
                    reason: format!("reply longer than {MAX_LINE} bytes without a newline"),
                })
            }
            Ok(_) => Ok(line.trim_end().to_owned()),
            Err(e) => Err(DashboardError::Io {
                endpoint: self.endpoint.clone(),
                command: command.into(),
                reason: e.to_string(),
            }),
        }
    }

    /// Sends one command and returns the reply line.
    pub fn command(&mut self, command: &str) -> Result<String, DashboardError> {
        self.writer
            .write_all(format!("{command}\n").as_bytes())
            .map_err(|e| DashboardError::Io {
                endpoint: self.endpoint.clone(),
                command: command.into(),
                reason: e.to_string(),
            })?;
        self.read_line(command)
    }

    fn expect(&mut self, command: &str, starts: &str) -> Result<String, DashboardError> {
        let reply = self.command(command)?;
        if reply.starts_with(starts) {
            Ok(reply)
        } else {
            Err(DashboardError::Refused {
                endpoint: self.endpoint.clone(),
                command: command.into(),
                reply,
            })
        }
    }

    /// `power on`.
    pub fn power_on(&mut self) -> Result<(), DashboardError> {
        self.expect("power on", "Powering on").map(drop)
    }
    /// `brake release`.
    pub fn brake_release(&mut self) -> Result<(), DashboardError> {
        self.expect("brake release", "Brake releasing").map(drop)
    }
    /// `play` (the loaded program).
    pub fn play(&mut self) -> Result<(), DashboardError> {
        self.expect("play", "Starting program").map(drop)
    }
    /// `stop` (the running program).
    pub fn stop(&mut self) -> Result<(), DashboardError> {
        self.expect("stop", "Stopped").map(drop)
    }
    /// `unlock protective stop`; refused by the controller within a few seconds of the stop.
    pub fn unlock_protective_stop(&mut self) -> Result<(), DashboardError> {
        self.expect("unlock protective stop", "Protective stop releasing")
            .map(drop)
    }
    /// `close safety popup`.
    pub fn close_safety_popup(&mut self) -> Result<(), DashboardError> {
        self.expect("close safety popup", "closing safety popup")
            .map(drop)
    }
    /// `robotmode` → e.g. `RUNNING`.
    pub fn robot_mode(&mut self) -> Result<String, DashboardError> {
        let r = self.expect("robotmode", "Robotmode: ")?;
        Ok(r["Robotmode: ".len()..].to_owned())
    }
    /// `safetymode` → e.g. `NORMAL`.
    pub fn safety_mode(&mut self) -> Result<String, DashboardError> {
        let r = self.expect("safetymode", "Safetymode: ")?;
        Ok(r["Safetymode: ".len()..].to_owned())
    }
    /// `safetystatus` → e.g. `NORMAL`, `PROTECTIVE_STOP`.
    pub fn safety_status(&mut self) -> Result<String, DashboardError> {
        let r = self.expect("safetystatus", "Safetystatus: ")?;
        Ok(r["Safetystatus: ".len()..].to_owned())
    }
    /// `is in remote control`.
    pub fn is_in_remote_control(&mut self) -> Result<bool, DashboardError> {
        Ok(self.command("is in remote control")?.trim() == "true")
    }
    /// `PolyscopeVersion` → the full reply, e.g. `URSoftware 5.21.0.0 (…)`.
    pub fn polyscope_version(&mut self) -> Result<String, DashboardError> {
        self.expect("PolyscopeVersion", "URSoftware")
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use std::net::TcpListener;

    /// A server that answers with a line that never ends (64 MiB of it here; the client reads at
    /// most `MAX_LINE` + 1 bytes of it whatever its length) gets a one-line error, not a hang
    /// or an allocation of the whole line.
    #[test]
    fn a_reply_line_without_an_end_is_refused_after_max_line_bytes() {
        let listener = TcpListener::bind("127.0.0.1:0").unwrap();
        let addr = listener.local_addr().unwrap();
        let server = std::thread::spawn(move || {
            let (mut s, _) = listener.accept().unwrap();
            // The client stops reading: the writes back up, then time out.
            s.set_write_timeout(Some(Duration::from_secs(1))).unwrap();
            s.write_all(b"Connected: Universal Robots Dashboard Server\n")
                .unwrap();
            let junk = vec![b'x'; 1 << 20];
            // Writes until the client is gone or stops reading.
            for _ in 0..64 {
                if s.write_all(&junk).is_err() {
                    break;
                }
            }
        });
        let mut c = DashboardClient::connect(addr, Duration::from_secs(2)).unwrap();
        let err = c.robot_mode().unwrap_err().to_string();
        assert!(err.contains("longer than 4096 bytes"), "{err}");
        assert!(!err.contains('\n'));
        // The connection is closed: the next command fails at once instead of reading junk.
        assert!(c.robot_mode().is_err());
        server.join().unwrap();
    }
}
