//! What a SADP rollout does to the UR5e backend, in one process against `sadp-ursim`: `reset`
//! (moveJ to the start), then servo steps that hold or nudge the pose; and the emulator with the
//! simulator's world embedded, which must start where the simulator does and serve the same
//! target points.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test helpers panic on failure

mod ur5e_common;

use sadp_core::{Action, Pose, TaskId};
use sadp_robot::kinematics::HOME_Q;
use sadp_robot::{Robot, SceneSpec};
use sadp_sim::{SimConfig, SimRobot};
use sadp_ur5e::{Ur5eConfig, Ur5eRobot};
use sadp_ursim::{RobotScene, UrSim, UrSimConfig};
use ur5e_common::{config, dist, sim};

const RUBBISH: SceneSpec = SceneSpec {
    task: TaskId::PutRubbishInBin,
    seed: 0,
};

/// Regression: the first servo step after `reset`'s moveJ used to interpolate from the moveJ
/// goal (joint angles) read as a pose, and the controller reported no IK solution.
#[test]
fn hold_and_nudge_steps_right_after_a_reset_by_movej() {
    let sim = sim();
    let mut robot = Ur5eRobot::connect(Ur5eConfig {
        home_q: Some(HOME_Q),
        ..config(&sim)
    })
    .unwrap();
    let obs = robot
        .reset(RUBBISH)
        .expect("reset moves to the home joints");
    let hold = Action::new(obs.proprio.tcp, 1.0).unwrap();
    robot.apply(&hold).expect("holding the pose after a moveJ");
    let sent = robot.last_sent_target().unwrap();
    assert!(dist(&sent, &obs.proprio.tcp.position) < 1e-9, "{sent:?}");
    let mut p = obs.proprio.tcp.position;
    p[2] -= 0.005;
    let nudge = Action::new(Pose::new(p, obs.proprio.tcp.orientation).unwrap(), 1.0).unwrap();
    robot.apply(&nudge).expect("a 5 mm step");
    assert!(dist(&sim.snapshot().tcp, &p) < 1e-3);
    // A second reset goes back by moveJ, and holding works again.
    let obs = robot.reset(RUBBISH).unwrap();
    robot
        .apply(&Action::new(obs.proprio.tcp, 1.0).unwrap())
        .expect("holding after the second reset");
}

/// The emulator embedding the simulator's `put_rubbish_in_bin`: the arm starts at the
/// simulator's start pose, observations carry the simulator's target points, a reset to another
/// seed re-arranges the world like the simulator's reset does, and the judge answers.
#[test]
fn embedded_simulator_scene_starts_where_the_simulator_does() {
    let (scene, start) = RobotScene::simulator(RUBBISH).unwrap();
    let emu = UrSim::start(UrSimConfig {
        initial_q: start,
        tcp_offset: scene.kinematics().tool().translation,
        powered: true,
        ..UrSimConfig::default()
    })
    .unwrap();
    emu.set_scene(Box::new(scene));
    let mut robot = Ur5eRobot::connect(config(&emu))
        .unwrap()
        .with_target_points(Box::new(emu.point_source()));

    let mut reference = SimRobot::new(SimConfig::default());
    for seed in [0, 3] {
        let spec = SceneSpec { seed, ..RUBBISH };
        let want = reference.reset(spec).unwrap();
        let names: Vec<String> = reference
            .scene_objects()
            .iter()
            .map(|s| (*s).to_owned())
            .collect();
        robot.set_target_objects(&names).unwrap();
        let got = robot.reset(spec).unwrap();
        assert!(
            dist(&got.proprio.tcp.position, &want.proprio.tcp.position) < 1e-6,
            "seed {seed}: TCP {:?} vs the simulator's {:?}",
            got.proprio.tcp,
            want.proprio.tcp
        );
        for (a, b) in got
            .proprio
            .joint_positions
            .iter()
            .zip(want.proprio.joint_positions)
        {
            assert!((a - b).abs() < 1e-6, "seed {seed}: joints");
        }
        assert_eq!(got.target_points.len(), want.target_points.len());
        assert!(!got.target_points.is_empty());
        let worst = got
            .target_points
            .iter()
            .zip(&want.target_points)
            .map(|(a, b)| dist(&a.map(f64::from), &b.map(f64::from)))
            .fold(0.0, f64::max);
        assert!(
            worst < 5e-3,
            "seed {seed}: points differ by up to {worst} m"
        );
        // Holding the start pose is a valid step, and the task is not done at the start.
        robot
            .apply(&Action::new(got.proprio.tcp, 1.0).unwrap())
            .expect("hold at the start");
        assert_eq!(robot.task_success().unwrap(), Some(false));
    }
    // Seeds lay the scene out differently: the reset really re-arranged the world.
    let a = reference.reset(RUBBISH).unwrap().target_points;
    let b = robot.observe().unwrap().target_points;
    assert!(dist(&a[0].map(f64::from), &b[0].map(f64::from)) > 1e-3);
}
