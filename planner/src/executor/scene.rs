//! What the scripted executor needs from a simulated scene (`sadp_robot::sim::SimRobot`
//! provides it): observations, actions, privileged object poses, and the simulator's judges of
//! primitive completion and task success.

use sadp_core::{Action, Observation, Pose, Subgoal};

/// A scene the scripted executor can run a plan in, with privileged access to object poses.
pub trait DemoScene {
    /// The current observation (proprio, target points, optional camera).
    fn observe(&mut self) -> Result<Observation, String>;
    /// Applies one control step.
    fn apply(&mut self, action: &Action) -> Result<(), String>;
    /// The privileged pose of a scene object (world frame), `None` if the scene has no such
    /// object.
    fn object_pose(&self, name: &str) -> Option<Pose>;
    /// Whether the subgoal's completion predicate holds now.
    fn primitive_complete(&self, subgoal: &Subgoal) -> bool;
    /// Whether the whole task has succeeded.
    fn task_success(&self) -> bool;
}
