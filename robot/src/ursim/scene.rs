//! The world the emulated arm acts in. With a scene embedded (e.g. the simulator's, through an
//! adapter), `sadp-ursim` is a UR5e stand-in for a whole SADP rollout: the scene follows the
//! arm's joints and gripper, and observations take their target points from it through the
//! same [`TargetPointSource`] interface a RealSense adapter implements.

use std::sync::Arc;

use crate::RobotError;
use crate::ur5e::TargetPointSource;

use super::{Shared, lock};

/// Scene steps happen every this many seconds of emulated time.
const SCENE_PERIOD: f64 = 0.01;

/// A world driven by the emulated arm.
pub trait EmulatedScene: Send + std::fmt::Debug {
    /// Advances the world by `dt` with the arm at joints `q` and the gripper at `gripper_opening`
    /// (0 closed … 1 open).
    fn step(&mut self, q: &[f64; 6], gripper_opening: f64, dt: f64);
    /// Points of the named objects in the robot base frame (metres), as a camera sees them now.
    fn target_points(&self, objects: &[String]) -> Result<Vec<[f32; 3]>, RobotError>;
}

pub(super) fn step(shared: &Shared, q: &[f64; 6], opening: f64, time: f64) {
    let mut scene = lock(&shared.scene);
    if let Some(s) = scene.as_mut() {
        // Step on the cycles that cross a scene period boundary.
        let k = (time / super::state::CYCLE).round() as u64;
        let every = (SCENE_PERIOD / super::state::CYCLE).round() as u64;
        if k.is_multiple_of(every.max(1)) {
            s.step(q, opening, SCENE_PERIOD);
        }
    }
}

/// Target points served by an emulator's embedded scene.
#[derive(Debug, Clone)]
pub struct UrSimPoints {
    shared: Arc<Shared>,
}

impl UrSimPoints {
    pub(super) fn new(shared: Arc<Shared>) -> Self {
        Self { shared }
    }
}

impl TargetPointSource for UrSimPoints {
    fn target_points(&mut self, objects: &[String]) -> Result<Vec<[f32; 3]>, RobotError> {
        match lock(&self.shared.scene).as_ref() {
            Some(s) => s.target_points(objects),
            None => Err(RobotError::NotReady(
                "sadp-ursim has no scene embedded: no target points".into(),
            )),
        }
    }
}
