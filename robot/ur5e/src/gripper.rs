//! Grippers: a parallel gripper wired to a standard digital output (high = close; the opening is
//! only the command), driven through RTDE inputs, or a Robotiq 2F-85 / Hand-E through the Robotiq
//! URCap's ASCII server on the controller (port 63352: `SET POS`, `GET POS`), which reports the
//! fingers' measured position — what the observation contract's `position` feedback needs.

use std::io::{BufRead, BufReader, Write};
use std::net::{SocketAddr, TcpStream};
use std::time::{Duration, Instant};

use sadp_robot::{GripperFeedback, RobotError};

use super::fields::Value;

/// Which gripper the cell has (`SADP_UR_GRIPPER`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GripperConfig {
    /// On standard digital output `pin`: no position feedback.
    DigitalOutput { pin: u8 },
    /// A Robotiq gripper through the URCap's ASCII server (`Ur5ePorts::gripper`).
    Robotiq,
}

impl Default for GripperConfig {
    fn default() -> Self {
        GripperConfig::DigitalOutput { pin: 0 }
    }
}

impl GripperConfig {
    /// What the opening in observations means with this gripper.
    pub fn feedback(self) -> GripperFeedback {
        match self {
            GripperConfig::DigitalOutput { .. } => GripperFeedback::Command,
            GripperConfig::Robotiq => GripperFeedback::Position,
        }
    }
}

/// A gripper driven through RTDE inputs.
pub trait GripperAdapter: Send + std::fmt::Debug {
    /// The RTDE input variables this adapter writes (added to the servo input recipe).
    fn input_names(&self) -> Vec<&'static str>;
    /// Values for those inputs for a command (1 = open, 0 = closed; ≥ 0.5 opens).
    fn input_values(&self, command: f64) -> Vec<Value>;
    /// The opening (0 closed … 1 open) from the controller's digital outputs and inputs.
    fn opening(&self, digital_outputs: u64, digital_inputs: u64) -> f64;
}

/// A gripper on standard digital output `pin` (0–7): the output high closes it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct DigitalOutputGripper {
    pub pin: u8,
}

impl GripperAdapter for DigitalOutputGripper {
    fn input_names(&self) -> Vec<&'static str> {
        vec!["standard_digital_output_mask", "standard_digital_output"]
    }

    fn input_values(&self, command: f64) -> Vec<Value> {
        let bit = 1u8 << self.pin.min(7);
        let close = command < 0.5;
        vec![Value::Uint8(bit), Value::Uint8(if close { bit } else { 0 })]
    }

    fn opening(&self, digital_outputs: u64, _digital_inputs: u64) -> f64 {
        // No feedback wired: the commanded state is the best estimate.
        if digital_outputs >> self.pin.min(7) & 1 == 1 {
            0.0
        } else {
            1.0
        }
    }
}

/// No RTDE inputs: the gripper is driven elsewhere (the Robotiq URCap's socket).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub(crate) struct NoRtdeGripper;

impl GripperAdapter for NoRtdeGripper {
    fn input_names(&self) -> Vec<&'static str> {
        Vec::new()
    }
    fn input_values(&self, _command: f64) -> Vec<Value> {
        Vec::new()
    }
    fn opening(&self, _digital_outputs: u64, _digital_inputs: u64) -> f64 {
        1.0
    }
}

/// Robotiq position 0 (open) … 255 (closed) as an opening 1 … 0.
pub fn robotiq_opening(pos: u8) -> f64 {
    1.0 - f64::from(pos) / 255.0
}

/// A client of the Robotiq URCap's ASCII server: `SET VAR v …` answered `ack`, `GET VAR`
/// answered `VAR v`. One request at a time, each bounded by the timeout.
#[derive(Debug)]
pub struct RobotiqGripper {
    addr: SocketAddr,
    reader: BufReader<TcpStream>,
    stream: TcpStream,
    /// The position last requested (0 open, 255 closed).
    requested: Option<u8>,
}

impl RobotiqGripper {
    /// Connects and activates the gripper (`SET ACT 1`, waits for `STA 3`), then enables motion
    /// at full speed and a moderate force (`GTO 1`, `SPE 255`, `FOR 150`).
    pub fn connect(addr: SocketAddr, timeout: Duration) -> Result<Self, RobotError> {
        let err = |reason: String| RobotError::Connection {
            endpoint: format!("gripper {addr}"),
            reason,
        };
        let stream = TcpStream::connect_timeout(&addr, timeout)
            .map_err(|e| err(format!("{e} (is the Robotiq URCap installed? SADP_UR_GRIPPER=digital for a gripper on a digital output)")))?;
        stream
            .set_read_timeout(Some(timeout))
            .map_err(|e| err(e.to_string()))?;
        stream
            .set_write_timeout(Some(timeout))
            .map_err(|e| err(e.to_string()))?;
        let _ = stream.set_nodelay(true);
        let reader = BufReader::new(stream.try_clone().map_err(|e| err(e.to_string()))?);
        let mut g = Self {
            addr,
            reader,
            stream,
            requested: None,
        };
        if g.get("STA")? != 3 {
            g.set("ACT 1")?;
            let deadline = Instant::now() + timeout.max(Duration::from_secs(3));
            while g.get("STA")? != 3 {
                if Instant::now() > deadline {
                    return Err(err("not activated (STA never reached 3)".into()));
                }
                std::thread::sleep(Duration::from_millis(20));
            }
        }
        g.set("GTO 1 SPE 255 FOR 150")?;
        g.requested = Some(g.get("PRE")?);
        Ok(g)
    }

    fn error(&self, reason: String) -> RobotError {
        RobotError::Connection {
            endpoint: format!("gripper {}", self.addr),
            reason,
        }
    }

    fn request(&mut self, line: &str) -> Result<String, RobotError> {
        self.stream
            .write_all(format!("{line}\n").as_bytes())
            .map_err(|e| self.error(format!("{line:?}: {e}")))?;
        let mut reply = String::new();
        match self.reader.read_line(&mut reply) {
            Ok(0) => Err(self.error(format!("{line:?}: connection closed"))),
            Ok(_) if reply.len() > 64 => Err(self.error(format!("{line:?}: reply too long"))),
            Ok(_) => Ok(reply.trim().to_owned()),
            Err(e) => Err(self.error(format!("{line:?}: {e}"))),
        }
    }

    fn set(&mut self, vars: &str) -> Result<(), RobotError> {
        let reply = self.request(&format!("SET {vars}"))?;
        if reply != "ack" {
            return Err(self.error(format!("SET {vars}: answered {reply:?}, expected \"ack\"")));
        }
        Ok(())
    }

    /// `GET VAR` → its value (0–255).
    pub fn get(&mut self, var: &str) -> Result<u8, RobotError> {
        let reply = self.request(&format!("GET {var}"))?;
        reply
            .strip_prefix(var)
            .and_then(|v| v.trim().parse::<u8>().ok())
            .ok_or_else(|| self.error(format!("GET {var}: answered {reply:?}")))
    }

    /// Commands open (≥ 0.5) or closed, when that differs from the last request.
    pub fn command(&mut self, command: f64) -> Result<(), RobotError> {
        let pos = if command >= 0.5 { 0 } else { 255 };
        if self.requested != Some(pos) {
            self.set(&format!("POS {pos}"))?;
            self.requested = Some(pos);
        }
        Ok(())
    }

    /// The measured opening (0 closed … 1 open) from `GET POS`.
    pub fn opening(&mut self) -> Result<f64, RobotError> {
        Ok(robotiq_opening(self.get("POS")?))
    }

    /// The last requested command (1 open, 0 closed).
    pub fn requested_command(&self) -> f64 {
        match self.requested {
            Some(p) if p >= 128 => 0.0,
            _ => 1.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn digital_output_gripper_sets_only_its_pin() {
        let g = DigitalOutputGripper { pin: 3 };
        assert_eq!(g.input_values(0.0), vec![Value::Uint8(8), Value::Uint8(8)]);
        assert_eq!(g.input_values(1.0), vec![Value::Uint8(8), Value::Uint8(0)]);
        assert_eq!(g.opening(0b1000, 0), 0.0);
        assert_eq!(g.opening(0b0111, 0), 1.0);
    }
}
