//! `sadp-robot`: the [`Robot`] trait shared by every backend, and the backends themselves
//! (simulator, UR5e over RTDE), kinematics, teleop and perception.

mod robot;

pub use robot::{ApplyReport, Robot, RobotError, RobotStatus, SceneSpec};
