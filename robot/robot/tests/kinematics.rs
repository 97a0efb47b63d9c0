//! UR5e kinematics: check values from the DH parameters and FK∘IK round trips.

use std::f64::consts::{FRAC_PI_2, PI};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sadp_robot::kinematics::{
    KinematicsError, Transform, Ur5eKinematics, axis_angle_to_quaternion, quaternion_to_axis_angle,
};

fn close(a: [f64; 3], b: [f64; 3], tol: f64) -> bool {
    a.iter().zip(b).all(|(x, y)| (x - y).abs() <= tol)
}

#[test]
fn forward_kinematics_check_values() {
    let k = Ur5eKinematics::new();
    let p = k.forward(&[0.0; 6]).translation;
    assert!(close(p, [-0.8172, -0.2329, 0.0628], 1e-9), "{p:?}");
    let p = k
        .forward(&[0.0, -FRAC_PI_2, 0.0, -FRAC_PI_2, 0.0, 0.0])
        .translation;
    assert!(close(p, [0.0, -0.2329, 1.0794], 1e-9), "{p:?}");
}

#[test]
fn tool_offset_moves_tcp_along_flange_z() {
    let k = Ur5eKinematics::new().with_tool(Transform::from_translation([0.0, 0.0, 0.15]));
    // q = 0: flange z axis points along −y of the base.
    let p = k.forward(&[0.0; 6]).translation;
    assert!(close(p, [-0.8172, -0.2329 - 0.15, 0.0628], 1e-9), "{p:?}");
}

fn position_error(a: &Transform, b: &Transform) -> f64 {
    a.translation
        .iter()
        .zip(b.translation)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

fn rotation_error(a: &Transform, b: &Transform) -> f64 {
    a.rotation
        .iter()
        .flatten()
        .zip(b.rotation.iter().flatten())
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

#[test]
fn ik_round_trips_random_reachable_poses() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for tool in [
        Transform::IDENTITY,
        Transform::from_translation([0.0, 0.0, 0.174]),
    ] {
        let k = Ur5eKinematics::new().with_tool(tool);
        let mut total_solutions = 0;
        for _ in 0..500 {
            let q: [f64; 6] = std::array::from_fn(|_| rng.random_range(-PI..PI));
            let target = k.forward(&q);
            let sols = k.inverse_all(&target).expect("pose from FK is reachable");
            assert!(!sols.is_empty() && sols.len() <= 8);
            total_solutions += sols.len();
            for s in &sols {
                let got = k.forward(s);
                assert!(position_error(&got, &target) <= 1e-9, "{q:?} -> {s:?}");
                assert!(rotation_error(&got, &target) <= 1e-8, "{q:?} -> {s:?}");
            }
            // The nearest solution to the generating joints is the generating joints.
            let near = k.inverse_nearest(&target, &q).unwrap();
            let d = near
                .iter()
                .zip(q)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            assert!(d < 1e-6, "nearest {near:?} vs {q:?}");
        }
        // Generic poses have 8 solutions.
        assert!(total_solutions > 500 * 7, "{total_solutions}");
    }
}

#[test]
fn gripper_down_pose_above_table_is_reachable_near_home() {
    let k = Ur5eKinematics::new().with_tool(Transform::from_translation([0.0, 0.0, 0.174]));
    let home = [0.0, -FRAC_PI_2, FRAC_PI_2, -FRAC_PI_2, -FRAC_PI_2, 0.0];
    let down = axis_angle_to_quaternion([PI, 0.0, 0.0]);
    let target = Transform::from_position_quaternion([-0.5, -0.1, 0.1], down);
    let q = k.inverse_nearest(&target, &home).unwrap();
    assert!(position_error(&k.forward(&q), &target) < 1e-9);
    assert!(q.iter().all(|v| v.abs() <= 2.0 * PI));
}

#[test]
fn unreachable_and_non_finite_poses_are_errors() {
    let k = Ur5eKinematics::new();
    let far = Transform::from_translation([2.0, 0.0, 0.3]);
    assert!(matches!(
        k.inverse_all(&far),
        Err(KinematicsError::Unreachable { .. })
    ));
    let on_axis = Transform::from_translation([0.0, 0.0, 0.5]);
    let err = k.inverse_nearest(&on_axis, &[0.0; 6]).unwrap_err();
    assert!(err.to_string().contains("out of reach"), "{err}");
    let nan = Transform::from_translation([f64::NAN, 0.0, 0.0]);
    assert!(matches!(
        k.inverse_all(&nan),
        Err(KinematicsError::NotFinite { .. })
    ));
}

#[test]
fn axis_angle_round_trip() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for _ in 0..200 {
        let axis: [f64; 3] = std::array::from_fn(|_| rng.random_range(-1.0..1.0));
        let n = axis.iter().map(|v| v * v).sum::<f64>().sqrt();
        let angle = rng.random_range(0.0..3.1);
        let rv = axis.map(|v| v / n * angle);
        let back = quaternion_to_axis_angle(axis_angle_to_quaternion(rv));
        assert!(close(back, rv, 1e-12), "{rv:?} -> {back:?}");
    }
}
