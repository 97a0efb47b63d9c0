//! The real `sadp-ursim` binary for end-to-end tests: started on a free port base with the
//! simulator's `put_rubbish_in_bin` embedded, its control port's `status` read and parsed, and
//! every child process killed by a guard, pass or fail.

use std::io::{BufRead, BufReader, Write};
use std::net::{TcpListener, TcpStream};
use std::process::{Child, Command, Stdio};
use std::time::Duration;

use crate::sadp_ursim;

/// A child process that dies with the test, pass or fail.
pub struct Killed(pub Child);

impl Drop for Killed {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// RTDE lateness threshold (`SADP_UR_LATE_MS`) for runs against the emulator: it and `sadp-tui`
/// share a loaded 2-core CI machine, where a 100 ms gap between packages happens without any
/// fault. The 100 ms default and its fault path are tested on their own (`sadp-ur5e`'s
/// `late_packages_*` tests).
pub const LATE_MS: &str = "1000";

/// A running `sadp-ursim --scene put_rubbish_in_bin --seed 0 --powered` and its port base.
pub struct Emulator {
    pub child: Killed,
    pub base: u16,
}

impl Emulator {
    /// Starts the emulator on the first port base whose 8 ports are free (another test or
    /// process may take one between the check and the bind: then the next base is tried).
    /// Test binaries start at different `first_base`s (below 59,000), processes at different
    /// offsets above it.
    pub fn start(first_base: u16) -> Emulator {
        const TRIES: u16 = 40;
        let span = (60_000u16.saturating_sub(first_base) / 16)
            .saturating_sub(TRIES)
            .max(1);
        let first = first_base + (std::process::id() % u32::from(span)) as u16 * 16;
        for attempt in 0..TRIES {
            let base = first.wrapping_add(attempt * 8);
            if !(1024..60_000).contains(&base) || !ports_free(base) {
                continue;
            }
            let mut child = Killed(
                Command::new(sadp_ursim())
                    .args(["--port-base", &base.to_string(), "--powered"])
                    .args(["--scene", "put_rubbish_in_bin", "--seed", "0"])
                    .stdout(Stdio::piped())
                    .stderr(Stdio::piped())
                    .spawn()
                    .expect("spawn sadp-ursim"),
            );
            let mut line = String::new();
            if let Some(out) = child.0.stdout.take() {
                let _ = BufReader::new(out).read_line(&mut line);
            }
            if line.starts_with("sadp-ursim listening") {
                assert!(line.contains("scene put_rubbish_in_bin seed 0"), "{line}");
                return Emulator { child, base };
            }
            // It exited (a port was taken after all): try the next base.
            let _ = child.0.wait();
        }
        panic!("no free port base for sadp-ursim");
    }

    /// Kills the emulator now.
    pub fn kill(&mut self) {
        let _ = self.child.0.kill();
        let _ = self.child.0.wait();
    }

    /// `cmd` (a `sadp-tui --robot ur5e …`) pointed at this emulator: its ports, the embedded
    /// scene's target points, [`LATE_MS`].
    pub fn with_env(&self, mut cmd: Command) -> Command {
        cmd.env("SADP_UR_HOST", "127.0.0.1")
            .env("SADP_UR_PORT_BASE", self.base.to_string())
            .env("SADP_UR_POINTS", "ursim")
            .env("SADP_UR_LATE_MS", LATE_MS);
        cmd
    }

    /// One `status` request on a new connection to the control port (see [`Control`]).
    pub fn status(&self) -> String {
        self.control().status().raw
    }

    /// A connection to the emulator's control port (port base + 6).
    pub fn control(&self) -> Control {
        Control::connect(self.base)
    }
}

fn ports_free(base: u16) -> bool {
    (0..8).all(|i| TcpListener::bind(("127.0.0.1", base + i)).is_ok())
}

/// A connection to the emulator's control port, kept open for many `status` requests.
pub struct Control {
    reader: BufReader<TcpStream>,
}

impl Control {
    /// Connects to the control port of the emulator at `base`.
    pub fn connect(base: u16) -> Control {
        let s = TcpStream::connect(("127.0.0.1", base + 6)).expect("control port");
        s.set_read_timeout(Some(Duration::from_secs(5)))
            .expect("timeout");
        s.set_nodelay(true).expect("nodelay");
        Control {
            reader: BufReader::new(s),
        }
    }

    /// Asks `status` and parses the answer; panics if none comes within 5 s.
    pub fn status(&mut self) -> Status {
        self.try_status().expect("status answer")
    }

    /// Asks `status`; the error when the emulator does not answer within 5 s.
    pub fn try_status(&mut self) -> std::io::Result<Status> {
        self.reader.get_mut().write_all(b"status\n")?;
        let mut line = String::new();
        if self.reader.read_line(&mut line)? == 0 {
            return Err(std::io::ErrorKind::UnexpectedEof.into());
        }
        Ok(Status::parse(line.trim_end()))
    }
}

/// A parsed `status` line: `time=… robot_mode=… safety_mode=… program_running=… program=…
/// rtde_clients=… q=[…] last_stop="…"`.
#[derive(Debug, Clone, PartialEq)]
pub struct Status {
    /// Emulated time, seconds (500 Hz ticks).
    pub time: f64,
    pub program_running: bool,
    /// The joints as printed (exact: equal text is equal joints).
    pub q: String,
    /// Why the program last stopped (`-` when it has not).
    pub last_stop: String,
    /// The whole line.
    pub raw: String,
}

impl Status {
    /// The joints as numbers (rad).
    pub fn joints(&self) -> [f64; 6] {
        let values: Vec<f64> = self
            .q
            .trim_matches(['[', ']'])
            .split(',')
            .map(|v| v.trim().parse().expect("a joint in status"))
            .collect();
        values.try_into().expect("six joints in status")
    }

    /// The fastest joint's mean speed (rad/s) from `earlier` to this status.
    pub fn joint_speed_since(&self, earlier: &Status) -> f64 {
        let dt = self.time - earlier.time;
        let (a, b) = (earlier.joints(), self.joints());
        (0..6).map(|i| (b[i] - a[i]).abs()).fold(0.0, f64::max) / dt.max(1e-3)
    }

    fn parse(line: &str) -> Status {
        let field = |name: &str| {
            let at = line
                .find(&format!("{name}="))
                .unwrap_or_else(|| panic!("no {name} in status {line:?}"))
                + name.len()
                + 1;
            &line[at..]
        };
        let word = |name: &str| field(name).split(' ').next().unwrap_or("").to_owned();
        let q = field("q");
        let q_end = q.find(" last_stop").unwrap_or(q.len());
        Status {
            time: word("time").parse().expect("status time"),
            program_running: word("program_running") == "true",
            q: q[..q_end].to_owned(),
            last_stop: field("last_stop").trim_matches('"').to_owned(),
            raw: line.to_owned(),
        }
    }
}

/// When, in emulated time, the program was seen stopped and the joints at rest, polling the
/// control port as fast as it answers; `None` for a moment not seen within `limit` (emulated).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Settled {
    /// The first answer with `program_running=false`.
    pub stopped: Option<f64>,
    /// The first of two answers at least `REST_WINDOW` apart with the same joints, the program
    /// stopped.
    pub at_rest: Option<f64>,
    /// The last answer's status.
    pub last_time: f64,
}

/// Two answers this far apart (emulated seconds, 5 ticks) with the same joints: at rest.
pub const REST_WINDOW: f64 = 0.010;

impl Control {
    /// Polls `status` until the program is stopped and the joints are at rest, or `limit`
    /// emulated seconds after `from` have passed. Returns the times and the last status.
    pub fn wait_settled(&mut self, from: f64, limit: f64) -> (Settled, Status) {
        let mut settled = Settled {
            stopped: None,
            at_rest: None,
            last_time: from,
        };
        // The earliest answer with the joints of the latest one (the program stopped).
        let mut still: Option<Status> = None;
        loop {
            let s = self.status();
            settled.last_time = s.time;
            if !s.program_running {
                settled.stopped.get_or_insert(s.time);
                match &still {
                    Some(first) if first.q == s.q => {
                        if s.time - first.time >= REST_WINDOW {
                            settled.at_rest = Some(first.time);
                            return (settled, s);
                        }
                    }
                    _ => still = Some(s.clone()),
                }
            } else {
                still = None;
            }
            if s.time - from > limit {
                return (settled, s);
            }
            std::thread::sleep(Duration::from_millis(1));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_status_line_is_parsed() {
        let s = Status::parse(
            "time=12.346 robot_mode=7 safety_mode=1 program_running=false program=sadp \
             rtde_clients=0 q=[0.1, -1.5, 2.0, 0.0, 1.0, 0.5] last_stop=\"RTDE input watchdog: \
             no input_int_register_24 for 102 ms (minimum 10 Hz)\"",
        );
        assert_eq!(s.time, 12.346);
        assert!(!s.program_running);
        assert_eq!(s.q, "[0.1, -1.5, 2.0, 0.0, 1.0, 0.5]");
        assert_eq!(s.joints(), [0.1, -1.5, 2.0, 0.0, 1.0, 0.5]);
        assert!(
            s.last_stop.starts_with("RTDE input watchdog"),
            "{}",
            s.last_stop
        );
    }
}
