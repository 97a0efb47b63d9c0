//! Fault tests against `sadp-ursim`: a socket dropped mid-stream, a protective stop, malformed
//! packages (wrong size, unknown type), late packages, an e-stop, and recipes with unknown or
//! taken fields. Each stops motion, reports its cause in one line, and recovers or refuses.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test helpers panic on failure

mod ur5e_common;

use std::io::{Read, Write};
use std::net::TcpStream;
use std::time::Duration;

use sadp_core::{Action, Pose};
use sadp_robot::{Recovery, Robot, RobotStatus};
use sadp_ur5e::{DashboardClient, GripperConfig, RtdeClient, RtdeError, Ur5eConfig, Ur5eRobot};
use sadp_ursim::{Fault, Malformation, UrSim};
use ur5e_common::{config, dist, sim, wait_for};

fn target(robot: &mut Ur5eRobot, d: [f64; 3]) -> Action {
    let p = robot.observe().unwrap().proprio.tcp;
    let t = [
        p.position[0] + d[0],
        p.position[1] + d[1],
        p.position[2] + d[2],
    ];
    Action::new(Pose::new(t, p.orientation).unwrap(), 1.0).unwrap()
}

/// Starts a servo move, injects `fault` once the arm is moving, returns apply's error line.
fn fault_mid_motion(sim: &UrSim, robot: &mut Ur5eRobot, fault: Fault) -> String {
    let action = target(robot, [0.0, 0.09, 0.0]);
    let err = std::thread::scope(|s| {
        s.spawn(|| {
            wait_for(sim, "arm moving", |s| s.qd.iter().any(|v| v.abs() > 0.05));
            sim.inject(fault);
        });
        robot.apply(&action)
    })
    .expect_err("the fault interrupts the move");
    let line = err.to_string();
    assert!(!line.contains('\n'), "one line: {line}");
    // Motion stops on the controller.
    wait_for(sim, "arm at rest with the program stopped", |s| {
        !s.program_running && s.qd.iter().all(|v| *v == 0.0)
    });
    line
}

fn recover_and_move(sim: &UrSim, robot: &mut Ur5eRobot) {
    recover_and_move_with(sim, robot, Recovery::default());
}

fn recover_and_move_with(sim: &UrSim, robot: &mut Ur5eRobot, recovery: Recovery) {
    robot.recover(recovery).expect("recovers");
    assert_eq!(robot.status(), RobotStatus::Ready);
    // Re-primed at the actual pose: no jump when servoing resumes.
    let sent = robot.last_sent_target().unwrap();
    let tcp = sim.snapshot().tcp;
    assert!(
        dist(&sent, &tcp) < 1e-3,
        "re-primed at {sent:?}, the arm is at {tcp:?}: {} mm apart",
        dist(&sent, &tcp) * 1e3
    );
    let action = target(robot, [0.0, 0.0, 0.03]);
    robot.apply(&action).expect("moves again after recovery");
    assert!(dist(&sim.snapshot().tcp, &action.tcp.position) < 1e-3);
}

#[test]
fn dropped_socket_mid_stream_stops_and_recovers() {
    let sim = sim();
    let mut robot = Ur5eRobot::connect(config(&sim)).unwrap();
    let line = fault_mid_motion(&sim, &mut robot, Fault::DropConnections);
    assert!(
        line.contains("connection to RTDE") && line.contains("lost"),
        "{line}"
    );
    let last_stop = sim.snapshot().last_stop_reason.unwrap();
    assert!(last_stop.contains("watchdog"), "{last_stop}");
    assert!(matches!(robot.status(), RobotStatus::Fault { .. }));
    recover_and_move(&sim, &mut robot);
}

/// The Robotiq URCap's socket is dropped with the others: recovery connects to it again, and the
/// gripper reports and obeys as before.
#[test]
fn dropped_sockets_reconnect_the_robotiq_gripper_on_recover() {
    let sim = sim();
    let mut cfg = config(&sim);
    cfg.gripper = GripperConfig::Robotiq;
    let mut robot = Ur5eRobot::connect(cfg).unwrap();
    let open = robot.observe().unwrap().proprio.gripper;
    assert!(open > 0.9, "starts open: {open}");
    let line = fault_mid_motion(&sim, &mut robot, Fault::DropConnections);
    assert!(line.contains("lost"), "{line}");
    robot
        .recover(Recovery::default())
        .expect("recovers, the gripper's socket included");
    assert_eq!(robot.status(), RobotStatus::Ready);
    assert!(robot.observe().unwrap().proprio.gripper > 0.9);
    let mut close = target(&mut robot, [0.0, 0.0, 0.0]);
    close.gripper = 0.0;
    for _ in 0..20 {
        robot.apply(&close).expect("steps after recovery");
    }
    let shut = robot.observe().unwrap().proprio.gripper;
    assert!(
        shut < 0.1,
        "the fingers close on command after recovery: {shut}"
    );
}

#[test]
fn protective_stop_refuses_unlock_until_the_delay_then_recovers() {
    let sim = sim();
    let mut robot = Ur5eRobot::connect(config(&sim)).unwrap();
    let line = fault_mid_motion(&sim, &mut robot, Fault::ProtectiveStop);
    assert!(line.contains("protective stop"), "{line}");
    let mut dash =
        DashboardClient::connect(sim.addr(sim.ports().dashboard), Duration::from_secs(2)).unwrap();
    let reply = dash.command("unlock protective stop").unwrap();
    assert!(
        reply.starts_with("Cannot unlock protective stop"),
        "{reply}"
    );
    assert_eq!(dash.safety_status().unwrap(), "PROTECTIVE_STOP");
    // Recovery leaves a protective stop locked unless the operator confirms the unlock.
    let refused = robot.recover(Recovery::default()).unwrap_err().to_string();
    assert!(
        refused.contains("protective stop") && refused.contains("confirm the unlock"),
        "{refused}"
    );
    assert_eq!(dash.safety_status().unwrap(), "PROTECTIVE_STOP");
    let confirmed = Recovery {
        unlock_protective_stop: true,
    };
    recover_and_move_with(&sim, &mut robot, confirmed);
    assert_eq!(dash.safety_status().unwrap(), "NORMAL");
}

#[test]
fn malformed_packages_from_the_controller_are_reported_and_recovered() {
    for (m, cause) in [
        (Malformation::WrongSize, "smaller than the 3-byte header"),
        (Malformation::UnknownType, "unknown RTDE package type 0x51"),
    ] {
        let sim = sim();
        let mut robot = Ur5eRobot::connect(config(&sim)).unwrap();
        let line = fault_mid_motion(&sim, &mut robot, Fault::Malformed(m));
        assert!(line.contains(cause), "{line}");
        recover_and_move(&sim, &mut robot);
    }
}

#[test]
fn late_packages_hold_motion_and_recover() {
    let sim = sim();
    let mut robot = Ur5eRobot::connect(config(&sim)).unwrap();
    let line = fault_mid_motion(&sim, &mut robot, Fault::LatePackets { ms: 800 });
    assert!(line.contains("RTDE packages late"), "{line}");
    recover_and_move(&sim, &mut robot);
}

/// The default threshold (100 ms, what `--robot ur5e` uses unless `SADP_UR_LATE_MS` says
/// otherwise) on its own: a 600 ms gap is called late, and names the 100 ms.
#[test]
fn late_packages_at_the_default_threshold_hold_motion() {
    let sim = sim();
    let cfg = Ur5eConfig {
        late_after: Ur5eConfig::default().late_after,
        ..config(&sim)
    };
    assert_eq!(cfg.late_after, Duration::from_millis(100));
    let mut robot = Ur5eRobot::connect(cfg).unwrap();
    let line = fault_mid_motion(&sim, &mut robot, Fault::LatePackets { ms: 600 });
    assert!(line.contains("RTDE packages late"), "{line}");
    assert!(line.contains("for 100 ms"), "{line}");
    recover_and_move(&sim, &mut robot);
}

#[test]
fn emergency_stop_refuses_recovery_until_released() {
    let sim = sim();
    let mut robot = Ur5eRobot::connect(config(&sim)).unwrap();
    let line = fault_mid_motion(&sim, &mut robot, Fault::EmergencyStop);
    assert!(line.contains("emergency stop"), "{line}");
    let refused = robot.recover(Recovery::default()).unwrap_err().to_string();
    assert!(refused.contains("release the e-stop button"), "{refused}");
    sim.inject(Fault::ReleaseEmergencyStop);
    recover_and_move(&sim, &mut robot);
}

#[test]
fn unknown_and_taken_fields_are_refused_by_name() {
    let sim = sim();
    let addr = sim.addr(sim.ports().rtde);
    let mut a = RtdeClient::connect(addr, Duration::from_secs(2)).unwrap();
    a.negotiate_protocol_version().unwrap();
    let v = a.controller_version().unwrap();
    assert_eq!(v.major, 5);
    match a.setup_outputs(&["timestamp", "actual_q", "no_such_field"], 125.0) {
        Err(RtdeError::NotFound { names, .. }) => assert_eq!(names, ["no_such_field"]),
        other => panic!("{other:?}"),
    }
    match a.setup_inputs(&["input_int_register_30", "actual_q"]) {
        Err(e @ RtdeError::NotFound { .. }) => assert!(e.to_string().contains("actual_q")),
        other => panic!("{other:?}"),
    }
    a.setup_inputs(&["input_int_register_30"]).unwrap();
    let mut b = RtdeClient::connect(addr, Duration::from_secs(2)).unwrap();
    match b.setup_inputs(&["input_double_register_30", "input_int_register_30"]) {
        Err(e @ RtdeError::InUse { .. }) => {
            let line = e.to_string();
            assert!(line.contains("input_int_register_30"), "{line}");
            assert!(!line.contains("input_double_register_30"), "{line}");
        }
        other => panic!("{other:?}"),
    }
    // START without an output recipe is refused.
    assert!(matches!(b.start(), Err(RtdeError::Refused { .. })));
}

#[test]
fn malformed_requests_get_a_text_message_and_the_connection_closes() {
    let sim = sim();
    for bad in [&[0u8, 1, b'V'][..], &[0, 3, b'Z'][..]] {
        let mut s = TcpStream::connect(sim.addr(sim.ports().rtde)).unwrap();
        s.set_read_timeout(Some(Duration::from_secs(2))).unwrap();
        s.write_all(bad).unwrap();
        let mut reply = Vec::new();
        s.read_to_end(&mut reply).unwrap();
        assert_eq!(reply[2], b'M', "a text message first: {reply:?}");
        let text = String::from_utf8_lossy(&reply);
        assert!(text.contains("malformed RTDE package"), "{text}");
    }
    // The controller still serves well-behaved clients.
    let mut c = RtdeClient::connect(sim.addr(sim.ports().rtde), Duration::from_secs(2)).unwrap();
    c.negotiate_protocol_version().unwrap();
}

#[test]
fn a_powered_off_arm_is_refused_with_the_reason_when_power_on_is_not_allowed() {
    let sim = sim();
    // The workstation's default: connecting never powers the arm on or releases its brakes.
    assert!(!Ur5eConfig::default().power_on);
    let cfg = Ur5eConfig {
        power_on: false,
        ..config(&sim)
    };
    let err = Ur5eRobot::connect(cfg).unwrap_err().to_string();
    assert!(!err.contains('\n'), "one line: {err}");
    assert!(
        err.contains("robot mode POWER_OFF") && err.contains("SADP_UR_POWER_ON=1"),
        "{err}"
    );
    let snap = sim.snapshot();
    assert_eq!(snap.robot_mode, 3, "still powered off");
    assert!(!snap.program_running);
}
