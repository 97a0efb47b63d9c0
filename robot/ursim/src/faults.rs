//! Faults injected on command (tests, demos): what each does to the controller, and the text
//! form used by the control channel and the CLI (`protective_stop`, `estop`, `release_estop`,
//! `drop`, `late <ms>`, `malformed size|type`, `dashboard_down`, `dashboard_up`).

use super::motion::Motion;
use super::state::{Controller, robot_mode, safety_mode};

/// A fault to inject.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum Fault {
    /// A protective stop (as after a collision): motion stops, the program stops, and unlocking
    /// is refused until the unlock delay has passed.
    ProtectiveStop,
    /// The emergency-stop button is pressed: arm power off, program stopped.
    EmergencyStop,
    /// The emergency-stop button is released (the arm stays powered off).
    ReleaseEmergencyStop,
    /// Every RTDE and script connection is closed by the controller.
    DropConnections,
    /// RTDE output packages are held back for this many milliseconds of wall time (a stalled
    /// link, as a client's lateness check measures it, at any `UrSimConfig::speed`), then resume.
    LatePackets { ms: u64 },
    /// The next RTDE package to each client is malformed.
    Malformed(Malformation),
    /// The dashboard server stops answering: every command gets `Disconnected` and its
    /// connection closes, new connections close at once (a failing dashboard `stop`).
    DashboardDown,
    /// The dashboard server answers again.
    DashboardUp,
}

/// How a malformed package is broken.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Malformation {
    /// The header claims fewer bytes than the 3-byte header.
    WrongSize,
    /// An unknown package type byte.
    UnknownType,
}

impl Fault {
    /// Parses the control-channel form.
    pub fn parse(line: &str) -> Result<Fault, String> {
        let mut words = line.split_whitespace();
        let cmd = words.next().unwrap_or("");
        let arg = words.next();
        Ok(match (cmd, arg) {
            ("protective_stop", None) => Fault::ProtectiveStop,
            ("estop", None) => Fault::EmergencyStop,
            ("release_estop", None) => Fault::ReleaseEmergencyStop,
            ("drop", None) => Fault::DropConnections,
            ("late", Some(ms)) => Fault::LatePackets {
                ms: ms
                    .parse()
                    .map_err(|_| format!("late: {ms:?} is not a number of milliseconds"))?,
            },
            ("malformed", Some("size")) => Fault::Malformed(Malformation::WrongSize),
            ("malformed", Some("type")) => Fault::Malformed(Malformation::UnknownType),
            ("dashboard_down", None) => Fault::DashboardDown,
            ("dashboard_up", None) => Fault::DashboardUp,
            _ => {
                return Err(format!(
                    "unknown fault {line:?}: expected protective_stop, estop, release_estop, \
                     drop, late <ms>, malformed size|type, dashboard_down, dashboard_up"
                ));
            }
        })
    }
}

/// Puts the controller into a protective stop.
pub(crate) fn protective_stop(ctl: &mut Controller, why: &str) {
    ctl.safety_mode = safety_mode::PROTECTIVE_STOP;
    ctl.protective_stop_at = Some(ctl.time);
    let msg = format!("protective stop: {why}");
    ctl.stop_program(&msg);
    ctl.motion = Motion::Stop { decel: 20.0 };
}

/// Applies the controller-side part of a fault (connection faults are the servers' part).
pub(crate) fn apply(ctl: &mut Controller, fault: Fault) {
    match fault {
        Fault::ProtectiveStop => protective_stop(ctl, "injected"),
        Fault::EmergencyStop => {
            ctl.estop_pressed = true;
            ctl.safety_mode = safety_mode::ROBOT_EMERGENCY_STOP;
            ctl.stop_program("emergency stop pressed");
            ctl.robot_mode = robot_mode::POWER_OFF;
            ctl.motion = Motion::Hold;
            ctl.qd = [0.0; 6];
        }
        Fault::ReleaseEmergencyStop => {
            ctl.estop_pressed = false;
            if ctl.safety_mode == safety_mode::ROBOT_EMERGENCY_STOP {
                ctl.safety_mode = safety_mode::NORMAL;
            }
        }
        Fault::DropConnections
        | Fault::LatePackets { .. }
        | Fault::Malformed(_)
        | Fault::DashboardDown
        | Fault::DashboardUp => {}
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_every_fault_and_names_bad_ones() {
        assert_eq!(Fault::parse("late 250"), Ok(Fault::LatePackets { ms: 250 }));
        assert_eq!(
            Fault::parse("malformed type"),
            Ok(Fault::Malformed(Malformation::UnknownType))
        );
        assert_eq!(Fault::parse("estop"), Ok(Fault::EmergencyStop));
        assert!(Fault::parse("late soon").unwrap_err().contains("soon"));
        assert!(Fault::parse("explode").unwrap_err().contains("explode"));
    }

    #[test]
    fn protective_stop_stops_program_and_motion() {
        let mut c = Controller::new([0.0; 6], 5.0);
        c.robot_mode = robot_mode::RUNNING;
        c.program_running = true;
        apply(&mut c, Fault::ProtectiveStop);
        assert!(!c.program_running);
        assert_eq!(c.safety_mode, safety_mode::PROTECTIVE_STOP);
        assert!(
            c.last_stop_reason
                .as_deref()
                .unwrap()
                .contains("protective stop")
        );
    }
}
