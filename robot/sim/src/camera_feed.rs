//! [`SimCamera`]: the simulated cell's RGB-D camera as a [`Camera`] of its own, the way a
//! RealSense is one beside the arm: it renders the world the simulator last published (every
//! reset and observation publishes it), through the camera's optics and pose and, unless turned
//! off, the D435 depth model ([`DepthModel`]). A perception pipeline owns it like any camera;
//! [`crate::SimRobot::with_target_points`] then takes the observations' points from that pipeline.

use std::sync::{Arc, Mutex, MutexGuard};

use sadp_core::Clock;
use sadp_robot::RobotError;
use sadp_robot::camera::{Camera, CameraFrame, PinholeCamera, RenderItem};
use sadp_robot::depth_model::DepthModel;

/// The serial the simulated camera reports (its calibration is tied to it, as a RealSense's).
pub const SIM_CAMERA_SERIAL: &str = "sim-d435";

/// The simulated camera: optics and pose, and the depth model (`None`: ideal depth).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimCameraConfig {
    pub camera: PinholeCamera,
    pub depth: Option<DepthModel>,
}

impl SimCameraConfig {
    /// The cell's D435 at 640 × 480 ([`PinholeCamera::eye_to_hand_cell`]) with its depth model, or
    /// without it (`noisy` false: every visible surface exactly, no dropout).
    pub fn d435(noisy: bool) -> Self {
        Self {
            camera: PinholeCamera::eye_to_hand_cell(640, 480),
            depth: noisy.then_some(DepthModel::D435),
        }
    }
}

/// What the simulator last published: the world as the camera would see it.
#[derive(Debug, Default)]
pub(crate) struct Published {
    pub items: Vec<RenderItem>,
    pub t: f64,
    /// The scene's object names; object `i` renders with id `3 + i`.
    pub names: Vec<&'static str>,
    /// Mixed from the scene (task and seed): the noise of a scene's frames.
    pub scene_key: u64,
    /// Frames captured since the scene was reset.
    pub frames: u64,
}

pub(crate) type Shared = Arc<Mutex<Published>>;

pub(crate) fn lock(s: &Shared) -> MutexGuard<'_, Published> {
    s.lock().unwrap_or_else(|e| e.into_inner())
}

/// The simulated camera (see the module doc). Clones share the same published world.
#[derive(Debug, Clone)]
pub struct SimCamera {
    shared: Shared,
    config: SimCameraConfig,
}

impl SimCamera {
    pub(crate) fn new(shared: Shared, config: SimCameraConfig) -> Self {
        Self { shared, config }
    }

    /// The camera's optics, pose and depth model.
    pub fn config(&self) -> SimCameraConfig {
        self.config
    }

    /// The id `name` renders with in this scene's `CameraFrame::object_ids`, if it is one of
    /// its objects (what the stand-in segmenter reads).
    pub fn object_id(&self, name: &str) -> Option<u16> {
        let g = lock(&self.shared);
        g.names
            .iter()
            .position(|n| *n == name)
            .map(|i| 3 + i as u16)
    }

    /// The simulator's clock (the time of the last published world): frames are never older
    /// than the observation that asks for them.
    pub fn clock(&self) -> Arc<dyn Clock> {
        Arc::new(PublishedClock(self.shared.clone()))
    }
}

impl Camera for SimCamera {
    fn capture(&mut self) -> Result<CameraFrame, RobotError> {
        let (items, t, seed) = {
            let mut g = lock(&self.shared);
            g.frames += 1;
            (
                g.items.clone(),
                g.t,
                splitmix(g.scene_key ^ splitmix(g.frames)),
            )
        };
        let mut frame = self.config.camera.render(&items, t);
        if let Some(model) = &self.config.depth {
            let width = frame.depth.width as usize;
            model.apply(&mut frame.depth.data, width, seed);
        }
        Ok(frame)
    }

    fn serial(&self) -> Option<String> {
        Some(SIM_CAMERA_SERIAL.to_owned())
    }
}

struct PublishedClock(Shared);

impl Clock for PublishedClock {
    fn now(&self) -> f64 {
        lock(&self.0).t
    }
}

/// A 64-bit mix (splitmix64's finaliser).
pub(crate) fn splitmix(x: u64) -> u64 {
    let mut z = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}
