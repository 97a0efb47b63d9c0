//! The simulator behind the Robot trait: determinism, target points, errors and clamps, the
//! limits decorator, the camera.
#![allow(clippy::unwrap_used)]

mod sim_common;

use sadp_core::{Action, PROPRIO_DIM, Pose, Primitive, Subgoal, TaskId};
use sadp_robot::camera::Camera;
use sadp_robot::{Limited, Limits, Robot, RobotError, SceneSpec};
use sadp_sim::{SimConfig, SimRobot, gripper_down};
use sim_common::Script;

fn scripted_observations(seed: u64) -> Vec<sadp_core::Observation> {
    let mut sim = SimRobot::new(SimConfig {
        render: true,
        image_size: (32, 24),
        ..SimConfig::default()
    });
    sim.reset(SceneSpec {
        task: TaskId::PutRubbishInBin,
        seed,
    })
    .unwrap();
    let r = sim.object_pose("rubbish").unwrap().position;
    let mut out = Vec::new();
    for k in 0..30 {
        let z = (0.3 - 0.01 * k as f64).max(r[2]);
        let g = if k > 25 { 0.0 } else { 1.0 };
        let a = Action::new(Pose::new([r[0], r[1], z], gripper_down(0.0)).unwrap(), g).unwrap();
        sim.apply(&a).unwrap();
        out.push(sim.observe().unwrap());
    }
    out
}

#[test]
fn same_scene_seed_and_actions_give_bit_identical_observations() {
    let a = scripted_observations(5);
    let b = scripted_observations(5);
    assert_eq!(a, b);
    let c = scripted_observations(6);
    assert_ne!(
        a[0].target_points, c[0].target_points,
        "seed changes placement"
    );
}

#[test]
fn observation_has_proprio_and_only_named_points_inside_their_boxes() {
    for task in TaskId::ALL {
        let mut sim = SimRobot::default();
        let obs = sim.reset(SceneSpec { task, seed: 9 }).unwrap();
        assert_eq!(obs.proprio.to_vec().len(), PROPRIO_DIM);
        obs.validate().unwrap();
        let names = sim.scene_objects();
        assert!(!obs.target_points.is_empty());
        for pick in names {
            sim.set_target_objects(&[(*pick).to_owned()]).unwrap();
            let obs = sim.observe().unwrap();
            let (lo, hi) = sim.object_aabb(pick).unwrap();
            assert!(obs.target_points.len() >= 300, "{task}/{pick}");
            for p in &obs.target_points {
                for i in 0..3 {
                    let v = p[i] as f64;
                    assert!(
                        v >= lo[i] - 0.002 && v <= hi[i] + 0.002,
                        "{task}/{pick}: {p:?} outside {lo:?}..{hi:?}"
                    );
                }
            }
        }
        let err = sim.set_target_objects(&["unicorn".to_owned()]).unwrap_err();
        assert!(matches!(err, RobotError::UnknownObject(_)), "{err}");
    }
}

#[test]
fn bad_actions_are_errors_or_reported_clamps_and_never_nan() {
    let mut sim = SimRobot::default();
    sim.reset(SceneSpec {
        task: TaskId::OpenDrawer,
        seed: 1,
    })
    .unwrap();
    let tcp = sim.tcp_pose();
    let mut nan = Action::new(tcp, 1.0).unwrap();
    nan.tcp.position[0] = f64::NAN;
    let err = sim.apply(&nan).unwrap_err();
    assert!(matches!(err, RobotError::InvalidAction(_)), "{err}");
    assert!(err.to_string().contains("action[0]"), "{err}");

    let mut wide = Action::new(tcp, 1.0).unwrap();
    wide.gripper = 1.7;
    let report = sim.apply(&wide).unwrap();
    assert!(
        report.clamped.iter().any(|c| c.contains("gripper")),
        "{report:?}"
    );

    let far = Action::new(Pose::new([2.0, 0.0, 0.3], gripper_down(0.0)).unwrap(), 1.0).unwrap();
    let before = sim.joints();
    let err = sim.apply(&far).unwrap_err();
    assert!(matches!(err, RobotError::Unreachable(_)), "{err}");
    assert_eq!(
        sim.joints(),
        before,
        "an unreachable target does not move the arm"
    );

    let mut zero_q = Action::new(tcp, 1.0).unwrap();
    zero_q.tcp.orientation = [0.0; 4];
    assert!(sim.apply(&zero_q).is_err());
    sim.observe().unwrap().validate().unwrap();

    sim.stop().unwrap();
    assert!(matches!(
        sim.apply(&Action::new(tcp, 1.0).unwrap()),
        Err(RobotError::NotReady(_))
    ));
}

#[test]
fn limits_clamp_workspace_and_speed_and_report_it() {
    let mut robot = Limited::new(SimRobot::default(), Limits::default());
    robot
        .reset(SceneSpec {
            task: TaskId::SlideBlockToTarget,
            seed: 1,
        })
        .unwrap();
    let tcp = robot.observe().unwrap().proprio.tcp;
    // Below the table and far away: clamped in z and limited in step length.
    let a = Action::new(
        Pose::new([tcp.position[0], tcp.position[1], -0.2], tcp.orientation).unwrap(),
        1.0,
    )
    .unwrap();
    let report = robot.apply(&a).unwrap();
    assert!(
        report.clamped.iter().any(|c| c.contains("tcp.z")),
        "{report:?}"
    );
    assert!(
        report.clamped.iter().any(|c| c.contains("limited")),
        "{report:?}"
    );
    let z = robot.observe().unwrap().proprio.tcp.position[2];
    assert!(z >= tcp.position[2] - 0.051, "moved at most 5 cm: {z}");
    assert_eq!(robot.kind(), "sim");
}

#[test]
fn arm_respects_the_joint_speed_limit() {
    let mut sim = SimRobot::default();
    sim.reset(SceneSpec {
        task: TaskId::PutRubbishInBin,
        seed: 1,
    })
    .unwrap();
    let a = Action::new(Pose::new([0.6, 0.3, 0.1], gripper_down(1.0)).unwrap(), 1.0).unwrap();
    for _ in 0..5 {
        sim.apply(&a).unwrap();
        let obs = sim.observe().unwrap();
        for v in obs.proprio.joint_velocities {
            assert!(v.abs() <= std::f64::consts::PI + 1e-9, "{v}");
        }
    }
}

#[test]
fn camera_renders_aligned_depth_and_object_ids() {
    let mut sim = SimRobot::default();
    sim.reset(SceneSpec {
        task: TaskId::PutRubbishInBin,
        seed: 1,
    })
    .unwrap();
    let f = sim.capture().unwrap();
    let n = (f.intrinsics.width * f.intrinsics.height) as usize;
    assert_eq!(f.depth.data.len(), n);
    assert_eq!(f.object_ids.len(), n);
    assert_eq!(f.rgb.data.len(), n * 3);
    let table = f.object_ids.iter().filter(|&&i| i == 1).count();
    let objects = f.object_ids.iter().filter(|&&i| i >= 3).count();
    assert!(table > n / 4, "table visible: {table}");
    assert!(objects > 20, "objects visible: {objects}");
    for (d, id) in f.depth.data.iter().zip(&f.object_ids) {
        assert!(d.is_finite());
        assert_eq!(*d > 0.0, *id != 0);
    }
    sim.set_render(true);
    let obs = sim.observe().unwrap();
    assert!(obs.rgb.is_some() && obs.depth.is_some());
    obs.validate().unwrap();
}

#[test]
fn primitive_predicates_follow_a_pick() {
    let mut s = Script::new(TaskId::PutRubbishInBin, 4);
    let sg = |p, t: &str| Subgoal {
        text: String::new(),
        primitive: p,
        target: t.into(),
    };
    assert!(!s.sim.primitive_complete(&sg(Primitive::Grasp, "rubbish")));
    let r = s.pos("rubbish");
    s.go([r[0], r[1], r[2] + 0.1]);
    s.go(r);
    assert!(
        s.sim
            .primitive_complete(&sg(Primitive::Approach, "rubbish"))
    );
    s.grip(0.0);
    assert!(s.sim.primitive_complete(&sg(Primitive::Grasp, "rubbish")));
    assert!(!s.sim.primitive_complete(&sg(Primitive::Lift, "rubbish")));
    s.rel([0.0, 0.0, 0.15]);
    assert!(s.sim.primitive_complete(&sg(Primitive::Lift, "rubbish")));
    let d = s.sim.drop_point("bin").unwrap();
    assert!(!s.sim.primitive_complete(&sg(Primitive::MoveAbove, "bin")));
    s.go([d[0], d[1], d[2] + 0.1]);
    assert!(s.sim.primitive_complete(&sg(Primitive::MoveAbove, "bin")));
    assert!(!s.sim.primitive_complete(&sg(Primitive::Release, "bin")));
    s.grip(1.0);
    assert!(s.sim.primitive_complete(&sg(Primitive::Release, "bin")));
}

/// The operator's 3D view: every object's parts, posed where the physics has them, through the
/// limits decorator too; the camera only when observations carry its image; the judge.
#[test]
fn scene_view_poses_every_object_part_and_the_judge_sees_the_task() {
    let mut sim = Limited::new(SimRobot::new(SimConfig::default()), Limits::default());
    sim.reset(SceneSpec {
        task: TaskId::PutRubbishInBin,
        seed: 4,
    })
    .unwrap();
    let view = sim.scene_view().expect("the simulator knows its scene");
    assert_eq!(view.objects(), ["rubbish", "bin"]);
    assert!(view.camera.is_none(), "no image is rendered by default");
    let rubbish: Vec<_> = view
        .parts
        .iter()
        .filter(|p| p.object == "rubbish")
        .collect();
    assert_eq!(rubbish.len(), 1);
    let at = sim.inner().object_pose("rubbish").unwrap().position;
    assert_eq!(rubbish[0].pose.translation, at);
    assert_eq!(
        rubbish[0].shape,
        sadp_robot::Shape::Cuboid { half: [0.02; 3] }
    );
    assert_eq!(view.parts.iter().filter(|p| p.object == "bin").count(), 5);
    let judge = sim.success_judge().expect("the simulator judges");
    assert_eq!(judge.task_success().unwrap(), Some(false));

    let mut rendering = SimRobot::new(SimConfig {
        render: true,
        image_size: (32, 24),
        ..SimConfig::default()
    });
    let camera = Robot::scene_view(&rendering)
        .unwrap()
        .camera
        .expect("camera");
    let frame = rendering.capture().unwrap();
    assert_eq!(camera.intrinsics, frame.intrinsics);
    assert_eq!(camera.extrinsics, frame.extrinsics);
}
