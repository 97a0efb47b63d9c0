//! `sadp-ur5e`, the UR5e driver: RTDE client (30004), dashboard client (29999), the URScript servo
//! program uploaded to 30003, and [`Ur5eRobot`], the [`sadp_robot::Robot`] implementation on top
//! of them with safety gating, client-side limits and recovery. Configuration from environment
//! variables is the app's (`sadp-tui`); the emulator (`sadp-ursim`) depends on this crate's
//! protocol, never the reverse.

mod dashboard;
pub mod fields;
mod gripper;
mod link;
pub mod protocol;
mod robot;
mod rtde_client;
mod safety;
pub mod script;
mod stop;

pub use dashboard::{DashboardClient, DashboardError};
pub use gripper::{
    DigitalOutputGripper, GripperAdapter, GripperConfig, RobotiqGripper, robotiq_opening,
};
pub use robot::{Ur5eConfig, Ur5ePorts, Ur5eRobot};
pub use rtde_client::{ControllerVersion, DataPackage, Recipe, RtdeClient, RtdeError, RtdeEvent};
pub use safety::{ArmState, Workspace, gate};
pub use stop::Ur5eStop;
