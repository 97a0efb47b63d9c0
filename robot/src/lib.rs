//! `sadp-robot`: the [`Robot`] trait shared by every backend, and the backends themselves
//! (simulator, UR5e over RTDE), kinematics, teleop and perception.

pub mod calibration;
pub mod camera;
pub mod kinematics;
mod limits;
pub mod perception;
mod robot;
pub mod sim;
pub mod ur5e;
pub mod ursim;

pub use limits::{Limited, Limits};
pub use robot::{ApplyReport, Robot, RobotError, RobotStatus, SceneSpec};
