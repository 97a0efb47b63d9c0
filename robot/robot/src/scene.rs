//! What a robot backend can show of its scene to the operator's 3D view (Rerun): each object's
//! primitive parts, posed in the robot base frame, and the scene camera. The simulator knows
//! them; a real arm sees its scene only through perception and shows nothing here.

use crate::camera::PinholeCamera;
use crate::kinematics::Transform;
use crate::shape::Shape;

/// One primitive part of a scene object, posed in the robot base frame.
#[derive(Debug, Clone, PartialEq)]
pub struct ScenePart {
    /// The object's canonical name (`rubbish`, `bin`, `drawer`, …).
    pub object: String,
    /// The part's pose in the base frame (the shape is centred at its origin).
    pub pose: Transform,
    pub shape: Shape,
    pub colour: [u8; 3],
}

/// The scene as the robot backend knows it now.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SceneView {
    /// Every part of every object, object by object.
    pub parts: Vec<ScenePart>,
    /// The camera whose image observations carry, when they carry one.
    pub camera: Option<PinholeCamera>,
}

impl SceneView {
    /// The objects' names, each once, in scene order.
    pub fn objects(&self) -> Vec<&str> {
        let mut names: Vec<&str> = Vec::new();
        for p in &self.parts {
            if !names.contains(&p.object.as_str()) {
                names.push(&p.object);
            }
        }
        names
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn objects_are_listed_once_in_scene_order() {
        let part = |object: &str| ScenePart {
            object: object.into(),
            pose: Transform::IDENTITY,
            shape: Shape::Cuboid { half: [0.01; 3] },
            colour: [1, 2, 3],
        };
        let view = SceneView {
            parts: vec![part("bin"), part("bin"), part("rubbish"), part("bin")],
            camera: None,
        };
        assert_eq!(view.objects(), ["bin", "rubbish"]);
    }
}
