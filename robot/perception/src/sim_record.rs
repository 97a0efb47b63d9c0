//! Test sequences from any robot that is also a camera — the simulator's, with its known camera
//! pose and per-pixel object ids — written as a recorded sequence any [`super::ReplayCamera`] (or
//! `SADP_UR_POINTS=replay:FILE`) plays back. No TUI involved.

use std::path::Path;

use sadp_core::Action;
use sadp_robot::camera::Camera;
use sadp_robot::{Robot, RobotError};

use super::sequence::SequenceWriter;

/// Records `frames` frames of what `robot`'s camera sees, one per control step while the arm
/// holds its pose; the sequence's serial is `serial`. `robot` is left as it is after the last
/// frame (for ground-truth queries).
pub fn record_sequence<R: Robot + Camera>(
    path: &Path,
    serial: &str,
    robot: &mut R,
    frames: usize,
) -> Result<(), RobotError> {
    let mut writer = SequenceWriter::create(path, serial)?;
    for _ in 0..frames {
        let frame = robot.capture()?;
        writer.write(&frame)?;
        let now = robot.observe()?.proprio;
        robot.apply(&Action {
            tcp: now.tcp,
            gripper: now.gripper,
        })?;
    }
    writer.finish()?;
    Ok(())
}
