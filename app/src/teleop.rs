//! Teleoperation input: keyboard jogs and gamepad axes become a TCP twist, integrated over one
//! control period into an absolute target pose (the action contract of DESIGN.md §4.1).

use sadp_core::rotation::{axis_angle_to_quaternion, canonical_quaternion, quaternion_multiply};
use sadp_core::{Action as RobotAction, Pose};

/// Linear jog speed (m/s) and yaw rate (rad/s) of one keyboard jog.
pub(crate) const JOG_SPEED: f32 = 0.05;
pub(crate) const JOG_YAW: f32 = 0.3;
/// Gamepad stick deadzone (LeRobot uses 0.1).
pub(crate) const DEADZONE: f32 = 0.1;

/// The twist of a keyboard jog (`x+`, `yaw-`, …); None for an unknown axis.
pub(crate) fn jog_twist(axis: &str) -> Option<[f32; 6]> {
    let (i, sign) = match axis {
        "x+" => (0, 1.0),
        "x-" => (0, -1.0),
        "y+" => (1, 1.0),
        "y-" => (1, -1.0),
        "z+" => (2, 1.0),
        "z-" => (2, -1.0),
        "yaw+" => (5, 1.0),
        "yaw-" => (5, -1.0),
        _ => return None,
    };
    let mut t = [0.0; 6];
    t[i] = sign * if i < 3 { JOG_SPEED } else { JOG_YAW };
    Some(t)
}

/// The target pose after applying `twist` (linear m/s in the base frame, angular rad/s about the
/// base axes) for `dt` seconds from `tcp`, with the gripper command.
pub(crate) fn twist_action(tcp: Pose, twist: [f32; 6], gripper_open: bool, dt: f64) -> RobotAction {
    let mut p = tcp.position;
    for (i, v) in p.iter_mut().enumerate() {
        *v += f64::from(twist[i]) * dt;
    }
    let w = [twist[3], twist[4], twist[5]].map(|v| f64::from(v) * dt);
    // Recorded like every other command: in the tool-down hemisphere.
    let q = canonical_quaternion(quaternion_multiply(
        axis_angle_to_quaternion(w),
        tcp.orientation,
    ));
    let tcp = Pose::new(p, q).unwrap_or(tcp);
    RobotAction {
        tcp,
        gripper: if gripper_open { 1.0 } else { 0.0 },
    }
}

/// Applies the deadzone to a stick value and scales it to a speed.
pub(crate) fn stick(value: f32, scale: f32) -> f32 {
    if value.abs() < DEADZONE || !value.is_finite() {
        0.0
    } else {
        value.clamp(-1.0, 1.0) * scale
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn twist_moves_and_rotates_the_target() {
        let a = twist_action(Pose::IDENTITY, [0.1, 0.0, -0.2, 0.0, 0.0, 0.0], true, 0.5);
        assert!((a.tcp.position[0] - 0.05).abs() < 1e-6);
        assert!((a.tcp.position[2] + 0.1).abs() < 1e-6);
        assert_eq!(a.gripper, 1.0);
        let r = twist_action(
            Pose::IDENTITY,
            [0.0, 0.0, 0.0, 0.0, 0.0, std::f32::consts::PI],
            false,
            1.0,
        );
        // A half turn about z: quaternion (0, 0, 1, 0).
        assert!(
            (r.tcp.orientation[2].abs() - 1.0).abs() < 1e-6,
            "{:?}",
            r.tcp.orientation
        );
        assert_eq!(r.gripper, 0.0);
        assert!(jog_twist("w+").is_none());
        assert_eq!(jog_twist("z-").map(|t| t[2]), Some(-JOG_SPEED));
        assert_eq!(stick(0.05, 1.0), 0.0);
        assert_eq!(stick(0.5, 0.1), 0.05);
    }
}
