//! Scene objects (named, made of primitive parts) and articulated fixtures (drawer, hinged lid).

use rapier3d::prelude::RigidBodyHandle;

use sadp_robot::kinematics::Transform;
use sadp_robot::shape::{Shape, world_aabb};

/// How an object takes part in the physics.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ObjectKind {
    /// A dynamic rigid body the gripper can grasp (rubbish, block, meat, item, sponge, toy).
    Free,
    /// Fixed geometry (bin, grill, plate, box, cabinet).
    Static,
    /// A part of an articulated fixture moved by its joint (drawer, lid, handle).
    Fixture,
    /// A visual marker without collision (the slide target).
    Marker,
}

/// One primitive of an object, posed in the object's frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Part {
    pub local: Transform,
    pub shape: Shape,
    pub colour: [u8; 3],
}

/// A named scene object.
#[derive(Debug, Clone)]
pub(crate) struct SimObject {
    pub name: &'static str,
    pub kind: ObjectKind,
    pub parts: Vec<Part>,
    /// Rigid body carrying the object (none for markers).
    pub body: Option<RigidBodyHandle>,
    /// Current pose (refreshed from the physics after every substep).
    pub pose: Transform,
    /// Surface samples in the object frame (fixed at scene build, seeded).
    pub samples: Vec<[f64; 3]>,
}

impl SimObject {
    /// World AABB over all parts.
    pub(crate) fn aabb(&self) -> ([f64; 3], [f64; 3]) {
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for p in &self.parts {
            let (a, b) = world_aabb(&p.shape, &self.pose.mul(&p.local));
            for i in 0..3 {
                lo[i] = lo[i].min(a[i]);
                hi[i] = hi[i].max(b[i]);
            }
        }
        (lo, hi)
    }
}

/// The joint of an articulated fixture.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Joint {
    /// Slides along the unit `axis` (world); `q` metres of opening.
    Prismatic { axis: [f64; 3] },
    /// Rotates about the world line through `pivot` along the unit `axis`; `q` radians.
    Revolute { pivot: [f64; 3], axis: [f64; 3] },
}

/// An articulated fixture: a joint with limits and friction moving one or more objects.
///
/// The fixture's parts are kinematic bodies; its joint coordinate changes only when the gripper
/// pulls its handle while grasped, or pushes the moving part (closing direction), or (for a lid
/// past its balance angle) under gravity. Static friction holds it everywhere else.
#[derive(Debug, Clone)]
pub(crate) struct Fixture {
    pub joint: Joint,
    /// Objects moved by the joint (e.g. "drawer" and "handle"), with their closed poses.
    pub moving: Vec<(usize, Transform)>,
    pub q: f64,
    pub q_min: f64,
    pub q_max: f64,
    /// For a lid: below this angle gravity shuts it.
    pub falls_below: Option<f64>,
}

impl Fixture {
    /// Pose of a moving object (closed pose `closed`) at joint coordinate `q`.
    pub(crate) fn pose_at(&self, closed: &Transform, q: f64) -> Transform {
        match self.joint {
            Joint::Prismatic { axis } => {
                let mut t = *closed;
                for (i, a) in axis.iter().enumerate() {
                    t.translation[i] += a * q;
                }
                t
            }
            Joint::Revolute { pivot, axis } => {
                let r = rotation_about(axis, q);
                let to = Transform::from_translation(pivot);
                let back = Transform::from_translation(pivot.map(|v| -v));
                to.mul(&r).mul(&back).mul(closed)
            }
        }
    }

    /// Opening as a fraction of the joint range (0 = closed, 1 = fully open).
    pub(crate) fn fraction(&self) -> f64 {
        let span = (self.q_max - self.q_min).max(1e-9);
        ((self.q - self.q_min) / span).clamp(0.0, 1.0)
    }
}

/// Rotation by `angle` about the unit `axis`.
pub(crate) fn rotation_about(axis: [f64; 3], angle: f64) -> Transform {
    let (s, c) = (angle / 2.0).sin_cos();
    Transform::from_position_quaternion([0.0; 3], [axis[0] * s, axis[1] * s, axis[2] * s, c])
}
