//! Test sequences from the simulator's camera: a known camera pose and per-pixel object ids,
//! written as a recorded sequence any [`super::ReplayCamera`] (or `SADP_UR_POINTS=replay:FILE`)
//! plays back. No TUI involved.

use std::path::Path;

use sadp_core::Action;

use super::sequence::SequenceWriter;
use crate::camera::Camera;
use crate::sim::{SimConfig, SimRobot};
use crate::{Robot, RobotError, SceneSpec};

/// Records `frames` frames of `scene` seen by the simulator's default camera at `size` pixels,
/// one per control step while the arm holds its start pose; the serial is `sim`. Returns the
/// simulator as it is after the last frame (for ground-truth queries).
pub fn record_sim_sequence(
    path: &Path,
    scene: SceneSpec,
    frames: usize,
    size: (u32, u32),
) -> Result<SimRobot, RobotError> {
    let mut robot = SimRobot::new(SimConfig {
        image_size: size,
        ..SimConfig::default()
    });
    robot.reset(scene)?;
    let mut writer = SequenceWriter::create(path, "sim")?;
    for _ in 0..frames {
        let frame = robot.capture()?;
        writer.write(&frame)?;
        let hold = Action {
            tcp: robot.tcp_pose(),
            gripper: robot.gripper_opening(),
        };
        robot.apply(&hold)?;
    }
    writer.finish()?;
    Ok(robot)
}
