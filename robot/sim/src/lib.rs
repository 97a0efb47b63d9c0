//! The tabletop simulator: a UR5e-like arm with a parallel gripper on rapier3d, the nine scenes
//! of the paper, and a ray-cast RGB-D camera. [`SimRobot`] implements
//! [`sadp_robot::Robot`], [`sadp_robot::SuccessJudge`] and [`sadp_robot::DemoScene`] (for the scripted
//! executor).
//!
//! World frame = robot base frame (standard-DH frame 0), z up, table top at z = 0, objects in
//! front of the robot at +x. Deterministic: rapier runs single-threaded, placements come from a
//! seeded ChaCha8, so the same scene, seed and actions give bit-identical observations.

mod camera_feed;
mod judge;
mod layout;
mod object;
mod robot;
mod scenes;
mod world;

pub use camera_feed::{SIM_CAMERA_SERIAL, SimCamera, SimCameraConfig};
pub use judge::{DRAWER_CLOSED_FRACTION, DRAWER_OPEN_FRACTION, LID_CLOSED_ANGLE, LIFT_HEIGHT};
pub use object::ObjectKind;
pub use robot::{SimConfig, SimRobot, gripper_down};
pub use world::MAX_GAP;
