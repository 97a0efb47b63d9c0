//! The Robotiq URCap's ASCII gripper server (port 63352 on a controller; `B+7` for a port base
//! `B` ≠ 29999): `SET VAR v [VAR v …]` answered `ack`, `GET VAR` answered `VAR v`, the variables a
//! 2F-85 driver uses — `ACT` (activate), `GTO` (go to), `POS` (0 open … 255 closed; reads the
//! fingers' position), `PRE` (the requested position), `SPE`, `FOR`, `STA` (0 reset, 1
//! activating, 3 active), `OBJ` (0 moving, 1 / 2 stopped on contact opening / closing, 3 at the
//! request), `FLT` (0). With a scene embedded the fingers are the scene's (the simulator's, which
//! stop at an object's width) and `POS` reads them; without, they move freely over the stroke.

use std::io::{BufRead, BufReader, Write};
use std::net::{TcpListener, TcpStream};
use std::sync::Arc;
use std::time::Duration;

use super::{Shared, lock};

/// Full stroke time of the emulated fingers (s), as the simulator's (opening rate 4 / s).
const STROKE_S: f64 = 0.25;
/// Activation takes this long (s) of emulated time.
const ACTIVATION_S: f64 = 0.2;
/// A line longer than this closes the connection.
const MAX_LINE: usize = 256;

/// The gripper's registers and its fingers' free motion.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Robotiq {
    pub(crate) act: u8,
    pub(crate) gto: u8,
    pub(crate) pre: u8,
    pub(crate) spe: u8,
    pub(crate) force: u8,
    /// Fingers without a scene, 0 (open) … 255 (closed).
    pub(crate) pos: f64,
    /// Emulated time at which activation completes.
    activated_at: Option<f64>,
}

impl Default for Robotiq {
    fn default() -> Self {
        Self {
            act: 0,
            gto: 0,
            pre: 0,
            spe: 255,
            force: 150,
            pos: 0.0,
            activated_at: None,
        }
    }
}

impl Robotiq {
    /// Active (`STA 3`) at emulated time `now`.
    pub(crate) fn active(&self, now: f64) -> bool {
        self.act == 1 && self.activated_at.is_some_and(|t| now >= t)
    }

    fn sta(&self, now: f64) -> u8 {
        match (self.act, self.active(now)) {
            (0, _) => 0,
            (_, true) => 3,
            _ => 1,
        }
    }

    /// The command the fingers follow (1 open, 0 closed), once active and told to go.
    pub(crate) fn command(&self, now: f64) -> Option<f64> {
        (self.active(now) && self.gto == 1).then(|| 1.0 - f64::from(self.pre) / 255.0)
    }

    /// One controller cycle of `dt`: the free fingers move towards the request.
    pub(crate) fn step(&mut self, now: f64, dt: f64) {
        if self.command(now).is_none() {
            return;
        }
        let rate = 255.0 * dt / STROKE_S * (0.2 + 0.8 * f64::from(self.spe) / 255.0);
        let goal = f64::from(self.pre);
        self.pos = if self.pos < goal {
            (self.pos + rate).min(goal)
        } else {
            (self.pos - rate).max(goal)
        };
    }

    fn set(&mut self, var: &str, v: u8, now: f64) -> bool {
        match var {
            "ACT" => {
                if v == 1 && self.act != 1 {
                    self.activated_at = Some(now + ACTIVATION_S);
                } else if v == 0 {
                    self.activated_at = None;
                    self.gto = 0;
                }
                self.act = v.min(1);
            }
            "GTO" => self.gto = v.min(1),
            "POS" => self.pre = v,
            "SPE" => self.spe = v,
            "FOR" => self.force = v,
            "ATR" | "ARD" | "LBP" | "LRD" | "LBL" | "LGN" | "MOD" => {}
            _ => return false,
        }
        true
    }
}

/// The measured position (0 open … 255 closed): the scene's fingers when one is embedded.
fn position(shared: &Shared) -> u8 {
    let scene = lock(&shared.scene)
        .scene
        .as_mut()
        .and_then(|s| s.gripper_opening());
    let pos = match scene {
        Some(opening) => (1.0 - opening.clamp(0.0, 1.0)) * 255.0,
        None => lock(&shared.ctl).robotiq.pos,
    };
    pos.round().clamp(0.0, 255.0) as u8
}

/// The reply to one request line.
fn answer(shared: &Shared, line: &str) -> String {
    let mut words = line.split_whitespace();
    match words.next() {
        Some("SET") => {
            let rest: Vec<&str> = words.collect();
            if rest.is_empty() || !rest.len().is_multiple_of(2) {
                return "?".into();
            }
            let mut ctl = lock(&shared.ctl);
            let now = ctl.time;
            for pair in rest.chunks(2) {
                let Ok(v) = pair[1].parse::<u8>() else {
                    return "?".into();
                };
                if !ctl.robotiq.set(pair[0], v, now) {
                    return "?".into();
                }
            }
            "ack".into()
        }
        Some("GET") => {
            let Some(var) = words.next() else {
                return "?".into();
            };
            let value = {
                let ctl = lock(&shared.ctl);
                let (g, now) = (&ctl.robotiq, ctl.time);
                match var {
                    "ACT" => Some(g.act),
                    "GTO" => Some(g.gto),
                    "PRE" => Some(g.pre),
                    "SPE" => Some(g.spe),
                    "FOR" => Some(g.force),
                    "STA" => Some(g.sta(now)),
                    "FLT" => Some(0),
                    "POS" | "OBJ" => None,
                    _ => return "?".into(),
                }
            };
            if let Some(v) = value {
                return format!("{var} {v}");
            }
            let pos = position(shared);
            if var == "POS" {
                return format!("POS {pos}");
            }
            let ctl = lock(&shared.ctl);
            let g = &ctl.robotiq;
            let pre = g.pre;
            let free_moving = (g.pos - f64::from(pre)).abs() > 0.5;
            let obj = if pos.abs_diff(pre) <= 2 {
                3
            } else if free_moving {
                0
            } else if pre > pos {
                2
            } else {
                1
            };
            format!("OBJ {obj}")
        }
        _ => "?".into(),
    }
}

pub(super) fn spawn(l: TcpListener, shared: Arc<Shared>) -> std::thread::JoinHandle<()> {
    super::accept_loop(l, shared, serve)
}

fn serve(stream: TcpStream, shared: Arc<Shared>) {
    let id = shared.register(&stream);
    let _ = stream.set_read_timeout(Some(Duration::from_millis(200)));
    let Ok(mut out) = stream.try_clone() else {
        shared.unregister(id);
        return;
    };
    let mut reader = BufReader::new(stream);
    let mut line = String::new();
    while !shared.shutdown.load(std::sync::atomic::Ordering::SeqCst) {
        match reader.read_line(&mut line) {
            Ok(0) => break,
            Ok(_) if !line.ends_with('\n') && line.len() <= MAX_LINE => continue,
            Ok(_) if line.len() > MAX_LINE => break,
            Ok(_) => {
                let reply = answer(&shared, line.trim());
                line.clear();
                if out.write_all(format!("{reply}\n").as_bytes()).is_err() {
                    break;
                }
            }
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                ) =>
            {
                if line.len() > MAX_LINE {
                    break;
                }
            }
            Err(_) => break,
        }
    }
    shared.unregister(id);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn activation_then_motion_towards_the_request() {
        let mut g = Robotiq::default();
        assert!(g.set("ACT", 1, 0.0));
        assert_eq!(g.sta(0.1), 1);
        assert_eq!(g.sta(0.3), 3);
        assert!(g.set("GTO", 1, 0.3) && g.set("POS", 255, 0.3));
        assert_eq!(g.command(0.3), Some(0.0));
        let mut t = 0.3;
        for _ in 0..200 {
            g.step(t, 0.002);
            t += 0.002;
        }
        assert_eq!(g.pos, 255.0);
        assert!(!g.set("XYZ", 1, t));
    }
}
