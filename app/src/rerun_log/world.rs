//! The operator's 3D view of one step: the UR5e drawn from forward kinematics of the observed
//! joints, the gripper's fingers at the observed opening, the TCP and its trail, the target
//! points, the scene's objects and the camera (frustum and image) where the robot knows them.
//! Everything is in the robot base frame (`world`, Z up); no mesh assets are needed.

use anyhow::Result;

use sadp_core::{Observation, Pose};
use sadp_robot::camera::Intrinsics;
use sadp_robot::kinematics::{Transform, Ur5eKinematics};
use sadp_robot::{ScenePart, SceneView, Shape};

use super::RerunLog;

/// Radius of the drawn arm links (m): about the UR5e's tube radius.
const LINK_RADIUS: f32 = 0.035;
/// Radius of the drawn fingers and palm (m).
const FINGER_RADIUS: f32 = 0.008;
/// Finger length from the palm to the fingertip centre (the TCP), m.
const FINGER_LENGTH: f64 = 0.05;
/// The finger stroke the proprio opening (0 closed … 1 open) is a fraction of: the 2F-85's
/// 85 mm, as the simulator's gripper.
const GRIPPER_STROKE: f64 = 0.085;
/// Trail points kept (the TCP path of the last 200 s at 10 Hz).
const TRAIL_MAX: usize = 2000;

const LINK_COLOUR: [u8; 3] = [150, 170, 200];
const TOOL_COLOUR: [u8; 3] = [90, 90, 100];

/// A straight segment between two points of the base frame (m).
pub(super) type Segment = ([f64; 3], [f64; 3]);

/// The arm from the observed joints `q`: base → shoulder → elbow → wrist 1 → wrist 2 →
/// wrist 3 → flange (the UR5e's DH frames), then flange → the observed TCP (the tool).
pub(super) fn arm_segments(q: &[f64; 6], tcp: &Pose) -> Vec<Segment> {
    let frames = Ur5eKinematics::new().link_frames(q);
    let mut segments: Vec<Segment> = frames
        .windows(2)
        .map(|w| (w[0].translation, w[1].translation))
        .collect();
    segments.push((frames[6].translation, tcp.position));
    segments
}

/// The two fingers (palm → fingertip, either side of the TCP along its y axis, the closing
/// direction) and the palm between them, at `opening` (0 closed … 1 open).
pub(super) fn finger_segments(tcp: &Pose, opening: f64) -> Vec<Segment> {
    let t = Transform::from_pose(tcp);
    let half = opening.clamp(0.0, 1.0) * GRIPPER_STROKE / 2.0 + f64::from(FINGER_RADIUS);
    let at = |y: f64, z: f64| t.transform_point([0.0, y, z]);
    vec![
        (at(half, -FINGER_LENGTH), at(half, 0.0)),
        (at(-half, -FINGER_LENGTH), at(-half, 0.0)),
        (at(-half, -FINGER_LENGTH), at(half, -FINGER_LENGTH)),
    ]
}

/// Capsules along `segments` (Rerun's capsules extend along +Z from their translation).
fn capsules(segments: &[Segment], radius: f32, colour: [u8; 3]) -> rerun::Capsules3D {
    let f = |p: [f64; 3]| p.map(|v| v as f32);
    let lengths = segments.iter().map(|(a, b)| norm(sub(*b, *a)) as f32);
    rerun::Capsules3D::from_lengths_and_radii(lengths, std::iter::repeat_n(radius, segments.len()))
        .with_translations(segments.iter().map(|(a, _)| f(*a)))
        .with_quaternions(
            segments
                .iter()
                .map(|(a, b)| rerun::Quaternion::from_xyzw(z_to(sub(*b, *a)))),
        )
        .with_colors([rerun::Color::from_rgb(colour[0], colour[1], colour[2])])
}

/// The rotation (xyzw) taking +Z onto the direction of `d` (identity for a zero vector).
fn z_to(d: [f64; 3]) -> [f32; 4] {
    let n = norm(d);
    if n < 1e-12 {
        return [0.0, 0.0, 0.0, 1.0];
    }
    let d = d.map(|v| v / n);
    if d[2] < -1.0 + 1e-9 {
        return [1.0, 0.0, 0.0, 0.0];
    }
    // q = (z × d, 1 + z·d), normalised.
    let q = [-d[1], d[0], 0.0, 1.0 + d[2]];
    let qn = q.iter().map(|v| v * v).sum::<f64>().sqrt();
    q.map(|v| (v / qn) as f32)
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn norm(v: [f64; 3]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

fn rgb(c: [u8; 3]) -> rerun::Color {
    rerun::Color::from_rgb(c[0], c[1], c[2])
}

/// Where a part is centred (its pose's origin).
fn centre(p: &ScenePart) -> [f32; 3] {
    p.pose.translation.map(|v| v as f32)
}

/// The rotation of `t` as a Rerun quaternion.
fn quaternion(t: &Transform) -> rerun::Quaternion {
    rerun::Quaternion::from_xyzw(t.to_pose().orientation.map(|v| v as f32))
}

impl RerunLog {
    /// Logs the world as observed at `step`: the arm (`world/robot/arm`), the fingers
    /// (`world/robot/fingers`), the TCP with its axes, the gripper opening, the trail, the target
    /// points, and, from `scene` (what the robot knows of its scene, if anything), the objects
    /// (`world/objects/<name>`) and the camera (`world/camera`: pose, pinhole, image).
    pub(crate) fn log_observation(
        &mut self,
        step: u32,
        obs: &Observation,
        scene: Option<&SceneView>,
    ) -> Result<()> {
        if self.rec.is_none() {
            return Ok(());
        }
        let tcp = obs.proprio.tcp;
        let p = tcp.position.map(|v| v as f32);
        let q = tcp.orientation.map(|v| v as f32);
        self.trail.push(p);
        if self.trail.len() > TRAIL_MAX {
            self.trail.drain(..self.trail.len() - TRAIL_MAX);
        }
        let Some(rec) = self.at(step, obs.t) else {
            return Ok(());
        };
        let arm = arm_segments(&obs.proprio.joint_positions, &tcp);
        let (links, tool) = arm.split_at(arm.len() - 1);
        rec.log(
            "world/robot/arm",
            &capsules(links, LINK_RADIUS, LINK_COLOUR),
        )?;
        rec.log(
            "world/robot/arm/tool",
            &capsules(tool, LINK_RADIUS * 0.6, TOOL_COLOUR),
        )?;
        rec.log(
            "world/robot/fingers",
            &capsules(
                &finger_segments(&tcp, obs.proprio.gripper),
                FINGER_RADIUS,
                TOOL_COLOUR,
            ),
        )?;
        rec.log(
            "world/robot/tcp",
            &rerun::Transform3D::from_translation_rotation(p, rerun::Quaternion::from_xyzw(q)),
        )?;
        rec.log(
            "world/robot/gripper",
            &rerun::Scalars::single(obs.proprio.gripper),
        )?;
        rec.log(
            "world/robot/trail",
            &rerun::LineStrips3D::new([self.trail.clone()]),
        )?;
        rec.log(
            "world/target_points",
            &rerun::Points3D::new(obs.target_points.iter().copied()).with_radii([0.004]),
        )?;
        if let Some(scene) = scene {
            log_objects(rec, scene)?;
        }
        if let Some(img) = &obs.rgb {
            match scene.and_then(|s| s.camera) {
                Some(camera) => {
                    log_camera(rec, "world/camera", &camera.extrinsics, &camera.intrinsics)?;
                }
                // An image without a known camera: a nominal pinhole at the origin.
                None => rec.log(
                    "world/camera",
                    &rerun::Pinhole::from_focal_length_and_resolution(
                        [img.width as f32, img.width as f32],
                        [img.width as f32, img.height as f32],
                    ),
                )?,
            }
            rec.log(
                "world/camera",
                &rerun::Image::from_rgb24(img.data.clone(), [img.width, img.height]),
            )?;
        }
        Ok(())
    }
}

/// Logs every object of `scene` at `world/objects/<name>`: its boxes and cylinders, posed.
/// A camera at `path`: its pose in the base frame and its pinhole (so Rerun draws the frustum).
pub(super) fn log_camera(
    rec: &rerun::RecordingStream,
    path: &str,
    base_t_camera: &Transform,
    k: &Intrinsics,
) -> Result<()> {
    let r = base_t_camera.rotation;
    let columns = [0, 1, 2].map(|j| [r[0][j], r[1][j], r[2][j]].map(|v| v as f32));
    rec.log(
        path,
        &rerun::Transform3D::from_translation_mat3x3(
            base_t_camera.translation.map(|v| v as f32),
            columns,
        ),
    )?;
    rec.log(
        path,
        &rerun::Pinhole::from_focal_length_and_resolution(
            [k.fx as f32, k.fy as f32],
            [k.width as f32, k.height as f32],
        )
        .with_principal_point([k.cx as f32, k.cy as f32]),
    )?;
    Ok(())
}

fn log_objects(rec: &rerun::RecordingStream, scene: &SceneView) -> Result<()> {
    for name in scene.objects() {
        let parts = scene.parts.iter().filter(|p| p.object == name);
        let (mut boxes, mut cylinders) = (Vec::new(), Vec::new());
        for part in parts {
            match part.shape {
                Shape::Cuboid { half } => boxes.push((part, half)),
                Shape::Cylinder {
                    radius,
                    half_height,
                } => cylinders.push((part, radius, half_height)),
            }
        }
        let entity = format!("world/objects/{name}");
        if !boxes.is_empty() {
            rec.log(
                entity.as_str(),
                &rerun::Boxes3D::from_centers_and_half_sizes(
                    boxes.iter().map(|(p, _)| centre(p)),
                    boxes.iter().map(|(_, h)| h.map(|v| v as f32)),
                )
                .with_quaternions(boxes.iter().map(|(p, _)| quaternion(&p.pose)))
                .with_colors(boxes.iter().map(|(p, _)| rgb(p.colour)))
                .with_fill_mode(rerun::FillMode::Solid),
            )?;
        }
        if !cylinders.is_empty() {
            rec.log(
                entity.as_str(),
                &rerun::Cylinders3D::from_lengths_and_radii(
                    cylinders.iter().map(|(_, _, h)| (2.0 * h) as f32),
                    cylinders.iter().map(|(_, r, _)| *r as f32),
                )
                .with_centers(cylinders.iter().map(|(p, _, _)| centre(p)))
                .with_quaternions(cylinders.iter().map(|(p, _, _)| quaternion(&p.pose)))
                .with_colors(cylinders.iter().map(|(p, _, _)| rgb(p.colour)))
                .with_fill_mode(rerun::FillMode::Solid),
            )?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rotate(q: [f32; 4], v: [f64; 3]) -> [f64; 3] {
        let [x, y, z, w] = q.map(f64::from);
        let t = Transform::from_position_quaternion([0.0; 3], [x, y, z, w]);
        t.rotate_vector(v)
    }

    #[test]
    fn capsule_rotation_takes_z_onto_the_segment() {
        for d in [
            [1.0, 0.0, 0.0],
            [0.0, -2.0, 0.0],
            [0.3, 0.4, -0.5],
            [0.0, 0.0, 1.0],
            [0.0, 0.0, -3.0],
        ] {
            let z = rotate(z_to(d), [0.0, 0.0, 1.0]);
            let n = norm(d);
            for i in 0..3 {
                assert!((z[i] - d[i] / n).abs() < 1e-6, "{d:?} → {z:?}");
            }
        }
    }

    #[test]
    fn the_arm_runs_from_the_base_through_the_flange_to_the_tcp() {
        let kin = Ur5eKinematics::new().with_tool(Transform::from_translation([0.0, 0.0, 0.15]));
        let q = sadp_robot::kinematics::HOME_Q;
        let tcp = kin.forward(&q).to_pose();
        let arm = arm_segments(&q, &tcp);
        assert_eq!(arm.len(), 7, "six links and the tool");
        assert_eq!(arm[0].0, [0.0; 3], "starts at the base");
        // Consecutive segments join, and the shoulder is the UR5e's d1 above the base.
        for w in arm.windows(2) {
            assert_eq!(w[0].1, w[1].0);
        }
        assert!((arm[0].1[2] - 0.1625).abs() < 1e-9, "{:?}", arm[0].1);
        // The tool is 15 cm long and ends at the observed TCP.
        let (a, b) = arm[6];
        assert!((norm(sub(b, a)) - 0.15).abs() < 1e-9);
        assert_eq!(b, tcp.position);
    }

    #[test]
    fn the_fingers_open_with_the_gripper_about_the_tcp() {
        let tcp = Pose::new([0.4, 0.0, 0.3], [1.0, 0.0, 0.0, 0.0]).expect("pose");
        let gap = |opening: f64| {
            let f = finger_segments(&tcp, opening);
            norm(sub(f[0].1, f[1].1))
        };
        assert!((gap(1.0) - (GRIPPER_STROKE + 2.0 * f64::from(FINGER_RADIUS))).abs() < 1e-9);
        assert!(gap(0.0) < gap(0.5) && gap(0.5) < gap(1.0));
        // Tool down (180° about x): the fingertips are the lowest points, at the TCP height.
        let f = finger_segments(&tcp, 1.0);
        assert!((f[0].1[2] - 0.3).abs() < 1e-9 && f[0].0[2] > f[0].1[2]);
    }
}
