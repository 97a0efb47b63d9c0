//! The physics world: rapier3d bodies for the table and objects, kinematic colliders for the
//! wrist, palm and fingers following the joints, the grasp model and the fixtures' joints.

// Index loops over parallel fixed-size arrays (xyz, six joints) read clearer here.
#![allow(clippy::needless_range_loop)]

use rapier3d::prelude::*;

use super::object::{Fixture, Joint, ObjectKind, Part, SimObject};
use sadp_robot::kinematics::{Transform, Ur5eKinematics};
use sadp_robot::shape::Shape;

/// Physics substep (s).
pub(crate) const SUBSTEP_DT: f64 = 0.01;
/// Largest finger gap (m) at opening 1 (a Robotiq 2F-85-like gripper).
pub const MAX_GAP: f64 = 0.085;
/// Opening change per second (fraction of the full stroke).
const GRIPPER_RATE: f64 = 4.0;
/// Radius of the fingertip contact sphere used for pushing fixtures.
const TIP_RADIUS: f64 = 0.012;
/// Finger geometry: half extents (x, y, z) in the TCP frame.
const FINGER_HALF: [f64; 3] = [0.012, 0.006, 0.025];

/// A grasped object and its pose relative to the TCP (for fixture handles: the joint state at
/// the grasp).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Grasp {
    pub object: usize,
    pub rel: Transform,
    /// (fixture index, joint coordinate at grasp, TCP position at grasp) for a handle.
    pub fixture: Option<(usize, f64, [f64; 3])>,
}

/// Everything the physics steps.
pub(crate) struct World {
    pub physics: PhysicsWorld,
    pub objects: Vec<SimObject>,
    pub fixtures: Vec<Fixture>,
    pub kin: Ur5eKinematics,
    pub q: [f64; 6],
    pub opening: f64,
    pub grasp: Option<Grasp>,
    /// Kinematic bodies of the gripper: palm, finger (+y), finger (−y), wrist.
    gripper_bodies: [RigidBodyHandle; 4],
}

pub(crate) fn to_iso(t: &Transform) -> Pose {
    let q = t.to_pose().orientation;
    Pose::from_parts(
        Vector::new(
            t.translation[0] as f32,
            t.translation[1] as f32,
            t.translation[2] as f32,
        ),
        Rotation::from_xyzw(q[0] as f32, q[1] as f32, q[2] as f32, q[3] as f32).normalize(),
    )
}

/// Sets a kinematic body's next pose, keeping the quaternion in the hemisphere of the current one
/// (q and −q are the same rotation, but rapier would read the flip as a full turn in one step).
pub(crate) fn set_kinematic(body: &mut RigidBody, pose: Pose) {
    let mut pose = pose;
    let cur = *body.rotation();
    if cur.dot(pose.rotation) < 0.0 {
        pose.rotation = -pose.rotation;
    }
    body.set_next_kinematic_position(pose);
}

fn from_iso(p: &Pose) -> Transform {
    let r = p.rotation;
    let t = p.translation;
    Transform::from_position_quaternion(
        [t.x as f64, t.y as f64, t.z as f64],
        [r.x as f64, r.y as f64, r.z as f64, r.w as f64],
    )
}

fn collider_for(part: &Part, friction: f32) -> ColliderBuilder {
    let local = match part.shape {
        // rapier cylinders run along y; ours along z.
        Shape::Cylinder { .. } => part.local.mul(&super::object::rotation_about(
            [1.0, 0.0, 0.0],
            std::f64::consts::FRAC_PI_2,
        )),
        Shape::Cuboid { .. } => part.local,
    };
    let b = match part.shape {
        Shape::Cuboid { half } => {
            ColliderBuilder::cuboid(half[0] as f32, half[1] as f32, half[2] as f32)
        }
        Shape::Cylinder {
            radius,
            half_height,
        } => ColliderBuilder::cylinder(half_height as f32, radius as f32),
    };
    b.position(to_iso(&local)).friction(friction).density(400.0)
}

impl World {
    /// An empty world: gravity along −z, the table top at z = 0, the arm at `q`.
    pub(crate) fn new(kin: Ur5eKinematics, q: [f64; 6]) -> Self {
        let mut physics = PhysicsWorld::new();
        physics.gravity = Vector::new(0.0, 0.0, -9.81);
        physics.integration_parameters.dt = SUBSTEP_DT as f32;
        let table = ColliderBuilder::cuboid(0.8, 0.8, 0.02)
            .translation(Vector::new(0.4, 0.0, -0.02))
            .friction(0.6);
        physics.insert_collider(table, None);
        let mut gripper_bodies = [RigidBodyHandle::invalid(); 4];
        let shapes = [
            [0.03, 0.05, 0.045],
            FINGER_HALF,
            FINGER_HALF,
            [0.04, 0.04, 0.04],
        ];
        for (h, half) in gripper_bodies.iter_mut().zip(shapes) {
            let (b, _) = physics.insert(
                RigidBodyBuilder::kinematic_position_based(),
                ColliderBuilder::cuboid(half[0] as f32, half[1] as f32, half[2] as f32)
                    .friction(0.8),
            );
            *h = b;
        }
        let mut w = Self {
            physics,
            objects: Vec::new(),
            fixtures: Vec::new(),
            kin,
            q,
            opening: 1.0,
            grasp: None,
            gripper_bodies,
        };
        w.place_gripper(true);
        w
    }

    /// Adds a named object; `kind` decides its body (dynamic, fixed, kinematic or none).
    pub(crate) fn add_object(
        &mut self,
        name: &'static str,
        kind: ObjectKind,
        pose: Transform,
        parts: Vec<Part>,
        samples: Vec<[f64; 3]>,
    ) -> usize {
        let body = match kind {
            ObjectKind::Marker => None,
            _ => {
                let builder = match kind {
                    ObjectKind::Free => RigidBodyBuilder::dynamic().can_sleep(false),
                    ObjectKind::Static => RigidBodyBuilder::fixed(),
                    _ => RigidBodyBuilder::kinematic_position_based(),
                };
                let h = self.physics.insert_body(builder.pose(to_iso(&pose)));
                for p in &parts {
                    let friction = if kind == ObjectKind::Free { 0.5 } else { 0.6 };
                    self.physics
                        .insert_collider(collider_for(p, friction), Some(h));
                }
                Some(h)
            }
        };
        self.objects.push(SimObject {
            name,
            kind,
            parts,
            body,
            pose,
            samples,
        });
        self.objects.len() - 1
    }

    /// TCP pose at the current joints.
    pub(crate) fn tcp(&self) -> Transform {
        self.kin.forward(&self.q)
    }

    /// Finger gap (m).
    pub(crate) fn gap(&self) -> f64 {
        MAX_GAP * self.opening
    }

    fn place_gripper(&mut self, teleport: bool) {
        let tcp = self.tcp();
        let half_gap = self.gap() / 2.0 + FINGER_HALF[1];
        let locals = [
            [0.0, 0.0, -0.095],
            [0.0, half_gap, -FINGER_HALF[2] + 0.002],
            [0.0, -half_gap, -FINGER_HALF[2] + 0.002],
            [0.0, 0.0, -0.19],
        ];
        for (h, l) in self.gripper_bodies.iter().zip(locals) {
            let pose = to_iso(&tcp.mul(&Transform::from_translation(l)));
            if let Some(b) = self.physics.bodies.get_mut(*h) {
                if teleport {
                    b.set_position(pose, true);
                }
                set_kinematic(b, pose);
            }
        }
    }

    /// One physics substep: joints towards `target` at most `max_step` rad each (all joints
    /// arriving together), the gripper towards `command`, grasp, fixtures, then rapier.
    pub(crate) fn substep(&mut self, target: &[f64; 6], max_step: f64, command: f64) {
        let mut largest = 0.0_f64;
        for i in 0..6 {
            largest = largest.max((target[i] - self.q[i]).abs());
        }
        let scale = if largest > max_step {
            max_step / largest
        } else {
            1.0
        };
        for i in 0..6 {
            self.q[i] += (target[i] - self.q[i]) * scale;
        }
        self.update_gripper(command);
        self.place_gripper(false);
        self.update_fixtures();
        let tcp = self.tcp();
        if let Some(g) = self.grasp
            && g.fixture.is_none()
            && let Some(h) = self.objects[g.object].body
            && let Some(b) = self.physics.bodies.get_mut(h)
        {
            set_kinematic(b, to_iso(&tcp.mul(&g.rel)));
        }
        self.physics.step();
        self.refresh_poses();
    }

    pub(crate) fn refresh_poses(&mut self) {
        for o in &mut self.objects {
            if let Some(h) = o.body
                && let Some(b) = self.physics.bodies.get(h)
            {
                o.pose = from_iso(b.position());
            }
        }
    }

    fn update_gripper(&mut self, command: f64) {
        let closing = command < 0.5;
        let rate = GRIPPER_RATE * SUBSTEP_DT;
        if closing {
            if self.grasp.is_some() {
                return; // fingers rest on the held object
            }
            let next = (self.opening - rate).max(0.0);
            if let Some((idx, width)) = self.object_between_fingers()
                && MAX_GAP * next <= width + 0.002
            {
                self.opening = ((width + 0.002) / MAX_GAP).min(1.0);
                self.attach(idx);
                return;
            }
            self.opening = next;
        } else {
            if self.grasp.is_some() && command >= 0.5 {
                self.detach();
            }
            self.opening = (self.opening + rate).min(1.0);
        }
    }

    /// The graspable object (free object or fixture handle) whose centre lies between the finger
    /// pads and that is narrower than the open gripper, with its width across the fingers.
    fn object_between_fingers(&self) -> Option<(usize, f64)> {
        let tcp = self.tcp();
        let inv = tcp.inverse();
        let across = tcp.axis(1);
        let mut best = None;
        for (i, o) in self.objects.iter().enumerate() {
            let graspable =
                o.kind == ObjectKind::Free || (o.kind == ObjectKind::Fixture && o.name == "handle");
            if !graspable {
                continue;
            }
            let p = inv.transform_point(o.pose.translation);
            let width: f64 = o
                .parts
                .iter()
                .map(|part| {
                    let h = part.shape.half_extents();
                    let pose = o.pose.mul(&part.local);
                    2.0 * (0..3)
                        .map(|j| {
                            (pose.axis(j)[0] * across[0]
                                + pose.axis(j)[1] * across[1]
                                + pose.axis(j)[2] * across[2])
                                .abs()
                                * h[j]
                        })
                        .sum::<f64>()
                })
                .fold(0.0, f64::max);
            let inside = p[0].abs() <= 0.02
                && p[1].abs() <= self.gap() / 2.0
                && (-0.05..=0.02).contains(&p[2])
                && width <= MAX_GAP;
            if inside {
                best = Some((i, width));
            }
        }
        best
    }

    fn attach(&mut self, idx: usize) {
        let tcp = self.tcp();
        let rel = tcp.inverse().mul(&self.objects[idx].pose);
        let fixture = self
            .fixtures
            .iter()
            .position(|f| f.moving.iter().any(|(o, _)| *o == idx))
            .map(|fi| (fi, self.fixtures[fi].q, tcp.translation));
        if fixture.is_none()
            && let Some(h) = self.objects[idx].body
            && let Some(b) = self.physics.bodies.get_mut(h)
        {
            b.set_body_type(RigidBodyType::KinematicPositionBased, true);
        }
        self.grasp = Some(Grasp {
            object: idx,
            rel,
            fixture,
        });
    }

    fn detach(&mut self) {
        if let Some(g) = self.grasp.take()
            && g.fixture.is_none()
            && let Some(h) = self.objects[g.object].body
            && let Some(b) = self.physics.bodies.get_mut(h)
        {
            b.set_body_type(RigidBodyType::Dynamic, true);
            b.set_linvel(Vector::ZERO, true);
            b.set_angvel(Vector::ZERO, true);
        }
    }

    fn update_fixtures(&mut self) {
        let tcp = self.tcp().translation;
        for fi in 0..self.fixtures.len() {
            let mut q = self.fixtures[fi].q;
            let held = self
                .grasp
                .and_then(|g| g.fixture)
                .filter(|(f, _, _)| *f == fi);
            if let Some((_, q0, p0)) = held {
                if let Joint::Prismatic { axis } = self.fixtures[fi].joint {
                    let d: f64 = (0..3).map(|i| (tcp[i] - p0[i]) * axis[i]).sum();
                    q = q0 + d;
                }
            } else {
                q = self.pushed(fi, tcp, q);
                let f = &self.fixtures[fi];
                if let Some(limit) = f.falls_below
                    && q < limit
                {
                    q -= 4.0 * SUBSTEP_DT;
                }
            }
            let f = &mut self.fixtures[fi];
            f.q = q.clamp(f.q_min, f.q_max);
            let moving = f.moving.clone();
            for (oi, closed) in moving {
                let pose = self.fixtures[fi].pose_at(&closed, self.fixtures[fi].q);
                if let Some(h) = self.objects[oi].body
                    && let Some(b) = self.physics.bodies.get_mut(h)
                {
                    set_kinematic(b, to_iso(&pose));
                }
            }
        }
    }

    /// The joint coordinate after the fingertip pushes the fixture's moving parts shut.
    fn pushed(&self, fi: usize, tcp: [f64; 3], q: f64) -> f64 {
        let f = &self.fixtures[fi];
        let r = TIP_RADIUS;
        match f.joint {
            Joint::Prismatic { axis } => {
                let along: f64 = (0..3).map(|i| tcp[i] * axis[i]).sum();
                let mut out = q;
                for (oi, _) in &f.moving {
                    let o = &self.objects[*oi];
                    let (lo, hi) = o.aabb();
                    let lateral = (0..3).all(|i| {
                        axis[i].abs() > 0.5 || (tcp[i] >= lo[i] - r && tcp[i] <= hi[i] + r)
                    });
                    if !lateral {
                        continue;
                    }
                    // Extent of the part along the axis: the face the tip pushes.
                    let face: f64 = (0..3)
                        .map(|i| {
                            if axis[i] > 0.0 {
                                hi[i] * axis[i]
                            } else {
                                lo[i] * axis[i]
                            }
                        })
                        .sum();
                    let depth = face - (along - r);
                    if depth > 0.0 && depth < 0.03 {
                        out = out.min(q - depth);
                    }
                }
                out
            }
            Joint::Revolute { pivot, axis } => {
                let Some((oi, closed)) = f.moving.first() else {
                    return q;
                };
                let o = &self.objects[*oi];
                let Some(part) = o.parts.first() else {
                    return q;
                };
                let h = part.shape.half_extents();
                // Closed direction from the pivot to the lid centre, and the "up" direction.
                let c = closed.translation;
                let mut e1 = [c[0] - pivot[0], c[1] - pivot[1], c[2] - pivot[2]];
                let n = (e1[0] * e1[0] + e1[1] * e1[1] + e1[2] * e1[2])
                    .sqrt()
                    .max(1e-9);
                e1 = e1.map(|v| v / n);
                let e2 = [
                    axis[1] * e1[2] - axis[2] * e1[1],
                    axis[2] * e1[0] - axis[0] * e1[2],
                    axis[0] * e1[1] - axis[1] * e1[0],
                ];
                let v = [tcp[0] - pivot[0], tcp[1] - pivot[1], tcp[2] - pivot[2]];
                let lateral: f64 = (0..3).map(|i| v[i] * axis[i]).sum();
                let x: f64 = (0..3).map(|i| v[i] * e1[i]).sum();
                let y: f64 = (0..3).map(|i| v[i] * e2[i]).sum();
                let rho = x.hypot(y);
                if lateral.abs() > h[1] + r || rho > 2.0 * h[0] || rho < 0.01 {
                    return q;
                }
                let phi = y.atan2(x);
                let margin = (r + h[2]) / rho;
                if phi > q && phi - margin < q && phi - q < margin + 0.3 {
                    phi - margin
                } else {
                    q
                }
            }
        }
    }
}
