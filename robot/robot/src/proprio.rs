//! The observation contract's proprio, built in one place for every backend (DESIGN.md §4.1,
//! docs/FORMATS.md "The observation contract"):
//!
//! - joint positions and the TCP pose as the backend measures them;
//! - **joint velocities: the finite difference of the measured joint positions over the last
//!   control step**, divided by the contract's control period [`CONTROL_PERIOD`] — never a
//!   controller's instantaneous speed, which depends on how far the servo has settled when the
//!   state is read (the simulator and a UR5e disagreed by up to 0.42 rad/s before this);
//! - **the gripper opening as its position feedback reports it** ([`GripperFeedback::Position`]:
//!   the simulator's fingers, a Robotiq 2F-85 through its URCap's `GET POS`), which stops at an
//!   object's width while holding. A gripper on a digital output reports only its command
//!   ([`GripperFeedback::Command`]); a bundle trained on position feedback is refused on it.

use sadp_core::{Pose, Proprio};

/// The contract's control period (s): one policy step at 10 Hz. Joint velocities are the joint
/// displacement over one step divided by this, whatever the step took on the robot's clock.
pub const CONTROL_PERIOD: f64 = 0.1;

pub use sadp_core::PROPRIO_CONTRACT;

/// What a backend's gripper opening means.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum GripperFeedback {
    /// Measured finger position (stops at an object's width while holding).
    Position,
    /// The last command only (0 closed, 1 open): no sensor wired.
    Command,
}

impl GripperFeedback {
    /// The name bundles record (`observation.gripper`): `position` or `command`.
    pub fn name(self) -> &'static str {
        match self {
            GripperFeedback::Position => "position",
            GripperFeedback::Command => "command",
        }
    }

    /// Parses a recorded name.
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "position" => Some(GripperFeedback::Position),
            "command" => Some(GripperFeedback::Command),
            _ => None,
        }
    }
}

impl std::fmt::Display for GripperFeedback {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Builds each observation's [`Proprio`] from what the backend measured (see the module docs).
/// A backend calls [`ProprioBuilder::begin_step`] when an `apply` starts moving the arm and
/// [`ProprioBuilder::build`] in every `observe`.
#[derive(Debug, Clone, PartialEq)]
pub struct ProprioBuilder {
    /// Joints when the step in progress began (taken by the next `build`).
    step_start: Option<[f64; 6]>,
    qd: [f64; 6],
}

impl Default for ProprioBuilder {
    fn default() -> Self {
        Self::new()
    }
}

impl ProprioBuilder {
    /// At rest: velocities zero until the first step.
    pub fn new() -> Self {
        Self {
            step_start: None,
            qd: [0.0; 6],
        }
    }

    /// A reset or a stop: the arm is at rest, velocities zero until the next step.
    pub fn rest(&mut self) {
        self.step_start = None;
        self.qd = [0.0; 6];
    }

    /// A control step starts with the arm at the measured joints `q` (call before moving it).
    pub fn begin_step(&mut self, q: [f64; 6]) {
        self.step_start = Some(q);
    }

    /// The proprio now: joints `q`, `tcp` and `gripper` (the opening the backend's gripper
    /// reports, of the kind the backend declares) as measured. The first build after a step
    /// sets the velocities from the joints' displacement over it; later builds keep them.
    pub fn build(&mut self, q: [f64; 6], tcp: Pose, gripper: f64) -> Proprio {
        if let Some(q0) = self.step_start.take() {
            self.qd = std::array::from_fn(|i| (q[i] - q0[i]) / CONTROL_PERIOD);
        }
        Proprio {
            joint_positions: q,
            joint_velocities: self.qd,
            tcp,
            gripper: gripper.clamp(0.0, 1.0),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pose() -> Pose {
        Pose::new([0.4, 0.0, 0.3], [1.0, 0.0, 0.0, 0.0]).unwrap()
    }

    #[test]
    fn velocities_are_the_step_displacement_over_the_control_period() {
        let mut b = ProprioBuilder::new();
        let q0 = [0.0, -1.0, 1.0, 0.0, 0.5, 0.0];
        assert_eq!(b.build(q0, pose(), 1.0).joint_velocities, [0.0; 6]);
        b.begin_step(q0);
        let q1 = [0.01, -1.02, 1.0, 0.0, 0.5, -0.005];
        let p = b.build(q1, pose(), 0.7);
        let want = [0.1, -0.2, 0.0, 0.0, 0.0, -0.05];
        for (a, w) in p.joint_velocities.iter().zip(want) {
            assert!((a - w).abs() < 1e-9, "{a} vs {w}");
        }
        assert_eq!(p.gripper, 0.7);
        // A second observation within the same step keeps the step's velocities, even though
        // the servo settled a little further meanwhile.
        let p2 = b.build([0.011, -1.02, 1.0, 0.0, 0.5, -0.005], pose(), 0.7);
        assert_eq!(p2.joint_velocities, p.joint_velocities);
        b.rest();
        assert_eq!(b.build(q1, pose(), 0.7).joint_velocities, [0.0; 6]);
    }

    #[test]
    fn opening_is_clamped_and_feedback_names_round_trip() {
        let mut b = ProprioBuilder::new();
        assert_eq!(b.build([0.0; 6], pose(), 1.3).gripper, 1.0);
        for g in [GripperFeedback::Position, GripperFeedback::Command] {
            assert_eq!(GripperFeedback::parse(g.name()), Some(g));
        }
        assert_eq!(GripperFeedback::parse("digital"), None);
    }
}
