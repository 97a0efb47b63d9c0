//! The observation contract's parity test (docs/FORMATS.md "The observation contract"): the same
//! scene seed and the same command sequence — reach the rubbish, grasp it, lift, carry, let go —
//! on the simulator and through the UR5e driver against `sadp-ursim` with the simulator's world
//! embedded and a Robotiq gripper (position feedback), give the same observations frame by frame
//! within the stated tolerances. Before the contract, joint velocities differed by up to
//! 0.42 rad/s and the gripper read 0.0 while holding (0.5 on the simulator).
#![allow(clippy::unwrap_used, clippy::expect_used)] // test helpers panic on failure

mod ur5e_common;

use sadp_core::{Action, Observation, Pose, TaskId};
use sadp_robot::{GripperFeedback, Robot, SceneSpec};
use sadp_sim::{SimConfig, SimRobot};
use sadp_ur5e::{GripperConfig, Ur5eRobot};
use sadp_ursim::{RobotScene, UrSim, UrSimConfig};
use ur5e_common::{config, dist};

/// Joints (rad), TCP (m), joint velocities (rad/s), target points (m).
const JOINTS: f64 = 5e-3;
const TCP: f64 = 2e-3;
const VELOCITY: f64 = 0.06;
const POINTS: f64 = 3e-3;
/// Gripper opening with the fingers at rest (equal), and while they move (the arm's step on
/// the emulator lasts 0.1 s or until the TCP settles, whichever is later, so the fingers can be
/// a fraction of a step further along).
const GRIPPER_AT_REST: f64 = 0.01;
const GRIPPER_MOVING: f64 = 0.2;

const SCENE: SceneSpec = SceneSpec {
    task: TaskId::PutRubbishInBin,
    seed: 11,
};

/// Steps of at most 1.5 cm from `from` to `to` (the scripted demonstrations' size).
fn path(from: [f64; 3], to: [f64; 3], out: &mut Vec<[f64; 3]>) {
    let n = (dist(&from, &to) / 0.015).ceil().max(1.0) as usize;
    for k in 1..=n {
        let s = k as f64 / n as f64;
        out.push(std::array::from_fn(|i| from[i] + (to[i] - from[i]) * s));
    }
}

/// The command sequence: (TCP position, gripper command) per step.
fn commands(start: [f64; 3], rubbish: [f64; 3]) -> Vec<([f64; 3], f64)> {
    let above = [rubbish[0], rubbish[1], rubbish[2] + 0.08];
    let lifted = [rubbish[0], rubbish[1], rubbish[2] + 0.10];
    let carried = [rubbish[0] + 0.04, rubbish[1] - 0.04, rubbish[2] + 0.10];
    let mut out = Vec::new();
    let mut p = Vec::new();
    path(start, above, &mut p);
    path(above, rubbish, &mut p);
    out.extend(p.drain(..).map(|x| (x, 1.0)));
    out.extend(std::iter::repeat_n((rubbish, 0.0), 5));
    path(rubbish, lifted, &mut p);
    path(lifted, carried, &mut p);
    out.extend(p.drain(..).map(|x| (x, 0.0)));
    out.extend(std::iter::repeat_n((carried, 1.0), 4));
    out
}

fn run(robot: &mut dyn Robot, first: Observation, seq: &[([f64; 3], f64)]) -> Vec<Observation> {
    let q = first.proprio.tcp.orientation;
    let mut obs = vec![first];
    for (at, grip) in seq {
        let action = Action::new(Pose::new(*at, q).unwrap(), *grip).unwrap();
        robot.apply(&action).expect("a step of the sequence");
        obs.push(robot.observe().unwrap());
    }
    obs
}

#[test]
fn simulator_and_ursim_observe_the_same_frames() {
    let mut reference = SimRobot::new(SimConfig::default());
    let sim_first = reference.reset(SCENE).unwrap();
    let rubbish = reference.object_pose("rubbish").unwrap().position;
    let seq = commands(sim_first.proprio.tcp.position, rubbish);
    let sim_obs = run(&mut reference, sim_first, &seq);

    let (scene, start) = RobotScene::simulator(SCENE).unwrap();
    let emu = UrSim::start(UrSimConfig {
        initial_q: start,
        tcp_offset: scene.kinematics().tool().translation,
        powered: true,
        ..UrSimConfig::default()
    })
    .unwrap();
    emu.set_scene(Box::new(scene));
    let mut robot = Ur5eRobot::connect(sadp_ur5e::Ur5eConfig {
        gripper: GripperConfig::Robotiq,
        ..config(&emu)
    })
    .unwrap()
    .with_target_points(Box::new(emu.point_source()));
    assert_eq!(robot.gripper_feedback(), GripperFeedback::Position);
    let ur_first = robot.reset(SCENE).unwrap();
    let ur_obs = run(&mut robot, ur_first, &seq);

    // The sequence grasps: the simulator's fingers stop on the rubbish while it is held.
    let held = sim_obs[seq.len() - 6].proprio.gripper;
    assert!(
        held > 0.1 && held < 0.9,
        "the simulator holds the rubbish at {held}"
    );

    let mut worst = [0.0f64; 5];
    for (k, (s, u)) in sim_obs.iter().zip(&ur_obs).enumerate() {
        let (sp, up) = (&s.proprio, &u.proprio);
        let joints = (0..6)
            .map(|i| (sp.joint_positions[i] - up.joint_positions[i]).abs())
            .fold(0.0, f64::max);
        let qd = (0..6)
            .map(|i| (sp.joint_velocities[i] - up.joint_velocities[i]).abs())
            .fold(0.0, f64::max);
        let tcp = dist(&sp.tcp.position, &up.tcp.position);
        let grip = (sp.gripper - up.gripper).abs();
        let points = s
            .target_points
            .iter()
            .zip(&u.target_points)
            .map(|(a, b)| dist(&a.map(f64::from), &b.map(f64::from)))
            .fold(0.0, f64::max);
        assert_eq!(s.target_points.len(), u.target_points.len(), "frame {k}");
        let fingers_rest = k >= 2
            && (sim_obs[k - 1].proprio.gripper - sp.gripper).abs() < 1e-9
            && (sim_obs[k - 2].proprio.gripper - sim_obs[k - 1].proprio.gripper).abs() < 1e-9;
        let grip_tol = if fingers_rest {
            GRIPPER_AT_REST
        } else {
            GRIPPER_MOVING
        };
        assert!(joints <= JOINTS, "frame {k}: joints {joints} rad apart");
        assert!(tcp <= TCP, "frame {k}: TCP {tcp} m apart");
        assert!(
            qd <= VELOCITY,
            "frame {k}: joint velocities {qd} rad/s apart"
        );
        assert!(
            grip <= grip_tol,
            "frame {k}: gripper {} (simulator) vs {} (ursim)",
            sp.gripper,
            up.gripper
        );
        assert!(
            points <= POINTS,
            "frame {k}: target points {points} m apart"
        );
        for (w, v) in worst.iter_mut().zip([joints, qd, tcp, grip, points]) {
            *w = w.max(v);
        }
    }
    eprintln!(
        "parity over {} frames: joints {:.2e} rad, velocities {:.3} rad/s, TCP {:.2e} m, gripper {:.3}, points {:.2e} m",
        sim_obs.len(),
        worst[0],
        worst[1],
        worst[2],
        worst[3],
        worst[4]
    );
}

/// A cell configured for a Robotiq gripper whose URCap server does not answer is refused at
/// connect in one line naming the gripper and the way out; a raw client speaks the URCap's ASCII
/// protocol to the emulator as public drivers do.
#[test]
fn the_robotiq_server_speaks_the_urcap_protocol_and_a_missing_one_is_one_line() {
    use std::io::{BufRead, BufReader, Write};
    let emu = UrSim::start(UrSimConfig {
        powered: true,
        ..UrSimConfig::default()
    })
    .unwrap();
    let stream = std::net::TcpStream::connect(emu.addr(emu.ports().gripper)).unwrap();
    let mut reader = BufReader::new(stream.try_clone().unwrap());
    let mut out = stream;
    let mut ask = |line: &str| {
        out.write_all(format!("{line}\n").as_bytes()).unwrap();
        let mut reply = String::new();
        reader.read_line(&mut reply).unwrap();
        reply.trim().to_owned()
    };
    assert_eq!(ask("GET STA"), "STA 0");
    assert_eq!(ask("SET ACT 1"), "ack");
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(5);
    while ask("GET STA") != "STA 3" {
        assert!(std::time::Instant::now() < deadline, "never activated");
    }
    assert_eq!(ask("SET GTO 1 SPE 255 POS 255"), "ack");
    assert_eq!(ask("GET PRE"), "PRE 255");
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(5);
    while ask("GET POS") != "POS 255" {
        assert!(
            std::time::Instant::now() < deadline,
            "the fingers never closed"
        );
    }
    assert_eq!(ask("GET OBJ"), "OBJ 3");
    assert_eq!(ask("SET XYZ 1"), "?");
    assert_eq!(ask("HELLO"), "?");

    let mut cfg = config(&emu);
    cfg.gripper = GripperConfig::Robotiq;
    cfg.ports.gripper = emu.ports().control.wrapping_add(1000);
    let err = Ur5eRobot::connect(cfg).unwrap_err().to_string();
    assert!(
        err.contains("gripper") && err.contains("SADP_UR_GRIPPER=digital") && !err.contains('\n'),
        "{err}"
    );
}
