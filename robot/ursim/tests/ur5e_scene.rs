//! `sadp-ursim` with an embedded scene: the scene follows the emulated arm, and `Ur5eRobot`'s
//! observations carry the scene's target points through the `TargetPointSource` interface.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test helpers panic on failure

mod ur5e_common;

use sadp_core::{Action, Pose, TaskId};
use sadp_robot::kinematics::Ur5eKinematics;
use sadp_robot::{Robot, RobotError, SceneSpec, TargetPointSource};
use sadp_ur5e::Ur5eRobot;
use sadp_ursim::{EmulatedScene, RemoteScenePoints};
use ur5e_common::{config, dist, sim};

/// A 2 cm block that the gripper picks up when it closes within 1 cm of the block's centre.
#[derive(Debug)]
struct BlockScene {
    centre: [f64; 3],
    held: bool,
    kin: Ur5eKinematics,
}

impl EmulatedScene for BlockScene {
    fn step(&mut self, q: &[f64; 6], opening: f64, _dt: f64) {
        let tcp = self.kin.forward(q).translation;
        if opening < 0.5 && (self.held || dist(&tcp, &self.centre) < 0.01) {
            self.held = true;
            self.centre = tcp;
        } else if opening >= 0.5 {
            self.held = false;
        }
    }

    fn target_points(&mut self, objects: &[String]) -> Result<Vec<[f32; 3]>, RobotError> {
        if let Some(o) = objects.iter().find(|o| o.as_str() != "block") {
            return Err(RobotError::UnknownObject(o.clone()));
        }
        let mut pts = Vec::new();
        for i in 0..3 {
            for j in 0..3 {
                let c = self.centre;
                pts.push([
                    (c[0] - 0.01 + 0.01 * i as f64) as f32,
                    (c[1] - 0.01 + 0.01 * j as f64) as f32,
                    (c[2] + 0.01) as f32,
                ]);
            }
        }
        Ok(pts)
    }
}

#[test]
fn observations_carry_scene_points_and_the_scene_follows_the_arm() {
    let sim = sim();
    let start = sim.snapshot().tcp;
    let block = [start[0], start[1] + 0.05, start[2] - 0.05];
    sim.set_scene(Box::new(BlockScene {
        centre: block,
        held: false,
        kin: Ur5eKinematics::new(),
    }));
    let mut robot = Ur5eRobot::connect(config(&sim))
        .unwrap()
        .with_target_points(Box::new(sim.point_source()));
    robot.set_target_objects(&["block".to_owned()]).unwrap();
    let obs = robot
        .reset(SceneSpec {
            task: TaskId::ALL[0],
            seed: 0,
        })
        .unwrap();
    assert_eq!(obs.target_points.len(), 9);
    let p = obs.target_points[4];
    assert!((p[2] as f64 - (block[2] + 0.01)).abs() < 1e-6, "{p:?}");

    // Go to the block, close the gripper, lift: the block's points rise with the TCP.
    let q = obs.proprio.tcp.orientation;
    // Each control step moves at most the step limit: step until there (as a policy does).
    let go = |robot: &mut Ur5eRobot, at: [f64; 3], grip: f64| {
        let action = Action::new(Pose::new(at, q).unwrap(), grip).unwrap();
        for _ in 0..20 {
            robot.apply(&action).unwrap();
            if dist(&sim.snapshot().tcp, &at) < 1e-3 {
                return;
            }
        }
        panic!("did not reach {at:?}");
    };
    go(&mut robot, block, 1.0);
    go(&mut robot, block, 0.0);
    let lifted = [block[0], block[1], block[2] + 0.06];
    go(&mut robot, lifted, 0.0);
    let obs = robot.observe().unwrap();
    let p = obs.target_points[4];
    assert!(
        (p[2] as f64 - (lifted[2] + 0.01)).abs() < 2e-3,
        "block followed the gripper: {p:?}"
    );
    let err = robot
        .set_target_objects(&["bin".to_owned()])
        .and_then(|_| robot.observe())
        .unwrap_err();
    assert!(err.to_string().contains("bin"), "{err}");
}

#[test]
fn another_process_reads_the_scene_points_over_the_control_channel() {
    let sim = sim();
    let control = sim.addr(sim.ports().control);
    let timeout = std::time::Duration::from_secs(2);
    let mut remote = RemoteScenePoints::new(control, timeout);
    let err = remote.target_points(&["block".to_owned()]).unwrap_err();
    assert!(err.to_string().contains("no scene embedded"), "{err}");
    let centre = [0.3, -0.2, 0.1];
    sim.set_scene(Box::new(BlockScene {
        centre,
        held: false,
        kin: Ur5eKinematics::new(),
    }));
    let local = sim
        .point_source()
        .target_points(&["block".to_owned()])
        .unwrap();
    let far = remote.target_points(&["block".to_owned()]).unwrap();
    assert_eq!(far, local);
    assert_eq!(far.len(), 9);
    let err = remote.target_points(&["bin".to_owned()]).unwrap_err();
    assert!(err.to_string().contains("bin"), "{err}");
}
