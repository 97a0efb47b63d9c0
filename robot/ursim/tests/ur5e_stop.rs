//! The operator's stop against `sadp-ursim`: taken from another thread while the robot is inside
//! a call (a reset's moveJ, a policy's servo step), it does not wait for that call. The joints
//! come to rest within 150 ms of the stop call (measured on the emulator's own clock, and within
//! a generous wall-clock bound for a loaded 2-core machine), the call returns `Stopped` at once,
//! nothing moves until the operator recovers, and a stop the dashboard cannot confirm is an
//! error, not a silent success. Figures: docs/RELIABILITY.md.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test helpers panic on failure

mod ur5e_common;

use std::sync::Arc;
use std::time::{Duration, Instant};

use sadp_core::{Action, Pose, TaskId};
use sadp_robot::{Recovery, Robot, RobotError, RobotStatus, SceneSpec, StopHandle};
use sadp_ur5e::{Ur5eConfig, Ur5eRobot};
use sadp_ursim::{Fault, UrSim, UrSimSnapshot};
use ur5e_common::{config, dist, sim, wait_for};

/// The acceptance bound, in the emulator's time.
const AT_REST_WITHIN_S: f64 = 0.150;
/// Wall-clock bound from the stop call to joints at rest: generous, the emulator and the test
/// share a loaded 2-core machine (measured figures are far lower: docs/RELIABILITY.md).
const WALL_BOUND: Duration = Duration::from_millis(1000);

/// A joint goal far from the home joints: a moveJ to it takes seconds at the reset speed.
fn far_q() -> [f64; 6] {
    let mut q = sadp_robot::kinematics::HOME_Q;
    q[0] += 0.9;
    q[1] += 0.3;
    q
}

fn at_rest(s: &UrSimSnapshot) -> bool {
    s.qd.iter().all(|v| *v == 0.0)
}

/// How long after the stop call the joints came to rest: (emulated s, wall time).
struct Latency {
    emulated: f64,
    wall: Duration,
}

/// Waits until the arm moves at speed (`at_speed`), stops it through `handle` and measures until
/// the joints are at rest.
fn stop_while_moving(
    sim: &UrSim,
    handle: &Arc<dyn StopHandle>,
    at_speed: impl Fn(&UrSimSnapshot) -> bool,
) -> Latency {
    wait_for(sim, "arm moving at speed", at_speed);
    let t0 = Instant::now();
    let e0 = sim.snapshot().time;
    handle.stop().expect("the dashboard confirms the stop");
    let rest = wait_for(sim, "joints at rest after the stop", at_rest);
    let wall = t0.elapsed();
    Latency {
        emulated: rest.time - e0,
        wall,
    }
}

fn check(what: &str, l: &Latency) {
    eprintln!(
        "{what}: joints at rest {:.1} ms (emulated) / {:.1} ms (wall) after the stop call",
        l.emulated * 1e3,
        l.wall.as_secs_f64() * 1e3
    );
    assert!(
        l.emulated < AT_REST_WITHIN_S,
        "{what}: {:.1} ms of emulated time",
        l.emulated * 1e3
    );
    assert!(l.wall < WALL_BOUND, "{what}: {:?} of wall time", l.wall);
}

fn assert_stopped(err: &RobotError, returned_after: Duration) {
    assert!(matches!(err, RobotError::Stopped(_)), "{err}");
    assert!(err.to_string().contains("stopped by the operator"), "{err}");
    assert!(
        returned_after < WALL_BOUND,
        "the interrupted call returned {returned_after:?} after the stop"
    );
}

#[test]
fn a_stop_interrupts_the_homing_move_j_and_the_joints_rest_within_150_ms() {
    let sim = sim();
    let mut robot = Ur5eRobot::connect(Ur5eConfig {
        home_q: Some(far_q()),
        ..config(&sim)
    })
    .unwrap();
    let handle = robot.stop_handle().expect("the UR5e has a stop handle");
    let scene = SceneSpec {
        task: TaskId::PutRubbishInBin,
        seed: 0,
    };
    let (latency, err, returned_after) = std::thread::scope(|s| {
        let worker = s.spawn(|| {
            let r = robot.reset(scene);
            (r, Instant::now())
        });
        // At the moveJ's cruise speed (0.25 rad/s on the fastest joint).
        let cruise = |s: &UrSimSnapshot| s.qd.iter().any(|v| v.abs() > 0.24);
        let latency = stop_while_moving(&sim, &handle, cruise);
        let stopped_at = Instant::now();
        let (r, returned) = worker.join().unwrap();
        let err = r.expect_err("the stop interrupts the reset");
        (latency, err, returned.saturating_duration_since(stopped_at))
    });
    check("homing moveJ", &latency);
    assert_stopped(&err, returned_after);
    // Interrupted: the arm is nowhere near the goal, and the program was stopped.
    let snap = sim.snapshot();
    let gap = snap
        .q
        .iter()
        .zip(far_q())
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(gap > 0.3, "stopped {gap} rad short of the goal");
    assert!(
        !snap.program_running,
        "the dashboard stop ended the program"
    );

    // Nothing moves until the operator recovers; recovery itself does not move the arm.
    assert!(matches!(robot.status(), RobotStatus::Stopped { .. }));
    assert!(handle.is_stopped());
    let hold = Action::new(robot.observe().unwrap().proprio.tcp, 1.0).unwrap();
    let refused = robot.apply(&hold).unwrap_err();
    assert!(matches!(refused, RobotError::Stopped(_)), "{refused}");
    let q_before = sim.snapshot().q;
    robot.recover(Recovery::default()).expect("recovers");
    assert!(!handle.is_stopped());
    assert_eq!(robot.status(), RobotStatus::Ready);
    assert!(dist(&sim.snapshot().q, &q_before) < 1e-9, "recovery moved");
    // The operator's next reset runs the homing move to its end.
    robot.reset(scene).expect("homing after recovery");
    let gap = sim
        .snapshot()
        .q
        .iter()
        .zip(far_q())
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(gap < 1e-6, "{gap}");
}

#[test]
fn a_stop_interrupts_a_policy_servo_step_and_the_joints_rest_within_150_ms() {
    let sim = sim();
    let mut robot = Ur5eRobot::connect(config(&sim)).unwrap();
    let handle = robot.stop_handle().unwrap();
    // The policy's far target: clamped to one limited step, servoed, and stopped on the way.
    let tcp = robot.observe().unwrap().proprio.tcp;
    let goal = [tcp.position[0], tcp.position[1] + 0.187, tcp.position[2]];
    let action = Action::new(Pose::new(goal, tcp.orientation).unwrap(), 1.0).unwrap();
    let (latency, err, returned_after) = std::thread::scope(|s| {
        let worker = s.spawn(|| {
            let r = robot.apply(&action);
            (r, Instant::now())
        });
        // Half way through the limited step, at the servo speed limit.
        let half = |s: &UrSimSnapshot| dist(&s.tcp, &tcp.position) > 0.02;
        let latency = stop_while_moving(&sim, &handle, half);
        let stopped_at = Instant::now();
        let (r, returned) = worker.join().unwrap();
        let err = r.expect_err("the stop interrupts the step");
        (latency, err, returned.saturating_duration_since(stopped_at))
    });
    check("policy servo step", &latency);
    assert_stopped(&err, returned_after);
    // Never farther than one limited step, whenever the stop came.
    let moved = dist(&sim.snapshot().tcp, &tcp.position);
    assert!(
        moved <= Ur5eConfig::default().max_step + 1e-3,
        "the TCP moved {moved} m"
    );
}

#[test]
fn a_stop_the_dashboard_cannot_confirm_is_an_error_and_the_arm_still_stops() {
    let sim = sim();
    let mut robot = Ur5eRobot::connect(Ur5eConfig {
        home_q: Some(far_q()),
        ..config(&sim)
    })
    .unwrap();
    let handle = robot.stop_handle().unwrap();
    sim.inject(Fault::DashboardDown);
    let err = std::thread::scope(|s| {
        let worker = s.spawn(|| robot.move_joints(far_q()));
        wait_for(&sim, "arm moving", |s| s.qd.iter().any(|v| v.abs() > 0.05));
        let err = handle
            .stop()
            .expect_err("no confirmation from the dashboard");
        let _ = worker.join().unwrap();
        err
    });
    let line = err.to_string();
    assert!(!line.contains('\n'), "one line: {line}");
    assert!(line.contains("NOT confirmed"), "{line}");
    // The RTDE path still stopped the arm; the program keeps running (only the dashboard stop
    // ends it), holding still.
    wait_for(&sim, "joints at rest", at_rest);
    assert!(handle.is_stopped());
    // Stopping through the robot reports the same failure.
    let again = robot.stop().expect_err("still unconfirmed");
    assert!(again.to_string().contains("NOT confirmed"), "{again}");
    // Once the dashboard answers, the stop is confirmed.
    sim.inject(Fault::DashboardUp);
    handle.stop().expect("confirmed");
    wait_for(&sim, "program stopped", |s| !s.program_running);
}
