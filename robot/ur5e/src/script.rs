//! The URScript program the workstation runs on the controller (`sadp_servo.script`), its
//! register protocol, and the client that uploads it to a script port (30003 by default).

use std::io::Write;
use std::net::{SocketAddr, TcpStream};
use std::time::Duration;

/// The program text, as uploaded.
const PROGRAM: &str = include_str!("sadp_servo.script");

/// The first line of the program; the emulator recognises the program by it.
pub const PROGRAM_HEADER: &str = "# sadp-servo v1";

/// `input_int_register_24`: the mode.
pub const REG_MODE: usize = 24;
/// `input_int_register_25`: the command sequence number.
pub const REG_SEQ: usize = 25;
/// `input_double_register_24..29`: target pose or joints.
pub const REG_TARGET: usize = 24;
/// `input_double_register_30`: servo lookahead time.
pub const REG_LOOKAHEAD: usize = 30;
/// `input_double_register_31`: servo gain.
pub const REG_GAIN: usize = 31;
/// `input_double_register_32`: move speed.
pub const REG_SPEED: usize = 32;
/// `input_double_register_33`: move acceleration.
pub const REG_ACCEL: usize = 33;
/// `output_int_register_24`: last sequence number the program saw.
pub const REG_ACK: usize = 24;
/// `output_int_register_25`: program status.
pub const REG_STATUS: usize = 25;

pub const MODE_HOLD: i32 = 0;
pub const MODE_SERVO_POSE: i32 = 1;
pub const MODE_SERVO_JOINTS: i32 = 2;
pub const MODE_MOVE_L: i32 = 3;
pub const MODE_MOVE_J: i32 = 4;
pub const MODE_STOP: i32 = 5;

pub const STATUS_IDLE: i32 = 0;
pub const STATUS_SERVOING: i32 = 1;
pub const STATUS_MOVING: i32 = 2;
pub const STATUS_ARRIVED: i32 = 3;
pub const STATUS_NO_IK: i32 = -1;

/// The program text.
pub fn program_text() -> String {
    PROGRAM.to_owned()
}

/// Uploads a program to a script port (primary 30001, secondary 30002 or real-time 30003); the
/// controller starts it at once, replacing the running one.
pub fn upload_program(addr: SocketAddr, text: &str, timeout: Duration) -> std::io::Result<()> {
    let mut s = TcpStream::connect_timeout(&addr, timeout)?;
    s.set_write_timeout(Some(timeout))?;
    s.write_all(text.as_bytes())?;
    if !text.ends_with('\n') {
        s.write_all(b"\n")?;
    }
    s.flush()?;
    s.shutdown(std::net::Shutdown::Write)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn program_is_one_def_with_matching_end_and_the_documented_registers() {
        let text = program_text();
        assert!(text.starts_with(PROGRAM_HEADER));
        assert_eq!(text.lines().filter(|l| l.starts_with("def ")).count(), 1);
        assert_eq!(text.lines().last(), Some("end"));
        // Every block opener has its `end` (a crude URScript balance check).
        let opens = text
            .lines()
            .map(str::trim)
            .filter(|l| {
                l.starts_with("def ")
                    || l.starts_with("thread ")
                    || l.starts_with("if ")
                    || l.starts_with("while ")
            })
            .count();
        let ends = text.lines().filter(|l| l.trim() == "end").count();
        assert_eq!(opens, ends);
        assert!(text.contains(&format!("read_input_integer_register({REG_MODE})")));
        assert!(text.contains(&format!("write_output_integer_register({REG_STATUS}, 3)")));
    }
}
