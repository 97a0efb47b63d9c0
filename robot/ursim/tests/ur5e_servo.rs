//! Our client against `sadp-ursim` on loopback: connect, recipes, 500 servo targets, reach a pose
//! within 1 mm; a far target clamped to the step limit (never an unsupervised move); observation
//! layout.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test helpers panic on failure

mod ur5e_common;

use sadp_core::{Action, Pose};
use sadp_robot::{Robot, RobotStatus};
use sadp_ur5e::{Ur5eConfig, Ur5eRobot};
use ur5e_common::{config, dist, sim, wait_for};

fn offset_action(robot: &mut Ur5eRobot, d: [f64; 3], gripper: f64) -> Action {
    let obs = robot.observe().unwrap();
    let p = obs.proprio.tcp;
    let target = [
        p.position[0] + d[0],
        p.position[1] + d[1],
        p.position[2] + d[2],
    ];
    Action::new(Pose::new(target, p.orientation).unwrap(), gripper).unwrap()
}

#[test]
fn streams_servo_targets_and_reaches_a_pose_within_1mm() {
    let sim = sim();
    // Steps of up to 8 cm: above the default step limit, which is tested on its own.
    let cfg = Ur5eConfig {
        max_step: 0.1,
        ..config(&sim)
    };
    let mut robot = Ur5eRobot::connect(cfg).expect("connects, powers up, starts program");
    assert!(robot.polyscope_version().starts_with("URSoftware 5."));
    assert_eq!(robot.status(), RobotStatus::Ready);
    let obs = robot.observe().unwrap();
    assert!(
        obs.t > 40.0,
        "controller timestamp starts above 40 s: {}",
        obs.t
    );
    assert_eq!(obs.proprio.to_vec().len(), 20);

    // A small square and back: each corner is reached within 1 mm, 500+ servo targets in all.
    let before = robot.packages();
    let mut goal = [0.0; 3];
    for d in [
        [0.06, 0.0, 0.0],
        [0.0, -0.06, 0.0],
        [-0.06, 0.0, 0.0],
        [0.0, 0.06, 0.05],
    ] {
        let action = offset_action(&mut robot, d, 1.0);
        let report = robot.apply(&action).expect("servo move");
        assert!(report.clamped.is_empty(), "{report:?}");
        goal = action.tcp.position;
        let obs = robot.observe().unwrap();
        assert!(
            dist(&obs.proprio.tcp.position, &goal) < 1e-3,
            "{:?}",
            obs.proprio.tcp
        );
    }
    let streamed = robot.packages() - before;
    assert!(streamed >= 500, "streamed {streamed} servo targets");
    // The emulator agrees, independently of the client's view.
    let snap = sim.snapshot();
    assert!(dist(&snap.tcp, &goal) < 1e-3, "{snap:?}");
    assert!(snap.program_running);
    assert_eq!(snap.program.as_deref(), Some("sadp_servo"));
}

#[test]
fn far_targets_are_clamped_to_the_step_limit_and_gripper_follows_digital_output() {
    let sim = sim();
    let mut robot = Ur5eRobot::connect(config(&sim)).unwrap();
    let start = sim.snapshot().tcp;
    let action = offset_action(&mut robot, [0.0, 0.2, -0.1], 0.0);
    let report = robot.apply(&action).unwrap();
    let max_step = Ur5eConfig::default().max_step;
    assert!(
        report
            .clamped
            .iter()
            .any(|n| n.contains("0.224 m away: step clamped to 0.04 m")),
        "{report:?}"
    );
    assert!(report.clamped.iter().all(|n| !n.contains("moveL")));
    // The arm moved one limited step towards the target, by servoing.
    let snap = sim.snapshot();
    let moved = dist(&snap.tcp, &start);
    assert!((moved - max_step).abs() < 1e-3, "moved {moved} m");
    let left = dist(&snap.tcp, &action.tcp.position);
    assert!((left - (0.2236 - max_step)).abs() < 2e-3, "{left} m left");
    assert_eq!(snap.digital_out & 1, 1, "gripper closed = DO0 high");
    let obs = robot.observe().unwrap();
    assert_eq!(obs.proprio.gripper, 0.0);
}

#[test]
fn workspace_clamp_is_reported_and_stop_refuses_further_actions() {
    let sim = sim();
    let mut robot = Ur5eRobot::connect(config(&sim)).unwrap();
    let obs = robot.observe().unwrap();
    let p = obs.proprio.tcp;
    // z below the table: clamped to z = 0 … which is far away, so the step is clamped too.
    let low = Action::new(
        Pose::new([p.position[0], p.position[1], -0.5], p.orientation).unwrap(),
        1.0,
    )
    .unwrap();
    let report = robot.apply(&low).unwrap();
    assert!(
        report.clamped.iter().any(|n| n.contains("target z")),
        "{report:?}"
    );
    assert!(
        report.clamped.iter().any(|n| n.contains("step clamped")),
        "{report:?}"
    );
    // One limited step down towards z = 0.
    let snap = sim.snapshot();
    let z = p.position[2] - Ur5eConfig::default().max_step;
    assert!((snap.tcp[2] - z).abs() < 1e-3, "{snap:?}");

    robot.stop().unwrap();
    assert!(matches!(robot.status(), RobotStatus::Stopped { .. }));
    let err = robot.apply(&low).unwrap_err().to_string();
    assert!(err.contains("stopped by the operator"), "{err}");
    wait_for(&sim, "program stopped", |s| !s.program_running);
}

#[test]
fn tcp_offset_moves_the_reported_tcp_along_the_flange_axis() {
    use sadp_ursim::{UrSim, UrSimConfig};
    let flange = UrSim::start(UrSimConfig::default()).unwrap().snapshot().tcp;
    let tool = UrSim::start(UrSimConfig {
        tcp_offset: [0.0, 0.0, 0.15],
        ..UrSimConfig::default()
    })
    .unwrap()
    .snapshot()
    .tcp;
    // At the home pose the flange z axis points down.
    assert!((dist(&flange, &tool) - 0.15).abs() < 1e-9);
    assert!(
        (flange[2] - tool[2] - 0.15).abs() < 1e-9,
        "{flange:?} {tool:?}"
    );
}
