//! What the scripted executor needs from a simulated scene — observations, actions, privileged
//! object geometry and the simulator's judges — and its implementation for
//! [`sadp_robot::sim::SimRobot`].

use sadp_core::{Action, Observation, Subgoal};
use sadp_robot::Robot;
use sadp_robot::sim::SimRobot;

/// A scene the scripted executor can run a plan in, with privileged access to object geometry.
pub trait DemoScene {
    /// The current observation (proprio, target points, optional camera).
    fn observe(&mut self) -> Result<Observation, String>;
    /// Applies one control step.
    fn apply(&mut self, action: &Action) -> Result<(), String>;
    /// World axis-aligned bounding box (min, max) of a scene object.
    fn object_aabb(&self, name: &str) -> Option<([f64; 3], [f64; 3])>;
    /// Where to let go of a held object to put it into / onto `name` (top centre of the opening).
    fn drop_point(&self, name: &str) -> Option<[f64; 3]>;
    /// Drawer opening as a fraction of its travel, if the scene has a drawer.
    fn drawer_opening(&self) -> Option<f64>;
    /// Whether the subgoal's completion predicate holds now.
    fn primitive_complete(&self, subgoal: &Subgoal) -> bool;
    /// Whether the whole task has succeeded.
    fn task_success(&self) -> bool;
}

impl DemoScene for SimRobot {
    fn observe(&mut self) -> Result<Observation, String> {
        Robot::observe(self).map_err(|e| e.to_string())
    }
    fn apply(&mut self, action: &Action) -> Result<(), String> {
        Robot::apply(self, action)
            .map(|_| ())
            .map_err(|e| e.to_string())
    }
    fn object_aabb(&self, name: &str) -> Option<([f64; 3], [f64; 3])> {
        SimRobot::object_aabb(self, name)
    }
    fn drop_point(&self, name: &str) -> Option<[f64; 3]> {
        SimRobot::drop_point(self, name)
    }
    fn drawer_opening(&self) -> Option<f64> {
        SimRobot::drawer_opening(self)
    }
    fn primitive_complete(&self, subgoal: &Subgoal) -> bool {
        SimRobot::primitive_complete(self, subgoal)
    }
    fn task_success(&self) -> bool {
        SimRobot::task_success(self)
    }
}
