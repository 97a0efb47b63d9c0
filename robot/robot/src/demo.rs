//! What the scripted executor needs from a simulated scene: observations, actions, privileged
//! object geometry and the scene's judges. The simulator (`sadp-sim`) implements it.

use sadp_core::{Action, Observation, Subgoal};

use crate::SuccessJudge;

/// A scene the scripted executor can run a plan in, with privileged access to object geometry;
/// its [`SuccessJudge`] says whether the whole task has succeeded.
pub trait DemoScene: SuccessJudge {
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
    /// The executor starts subgoal `index` of its plan (a scene that records, such as the
    /// scripted operator's, marks the segment; the default does nothing).
    fn begin_subgoal(&mut self, index: usize) {
        let _ = index;
    }
}
