//! [`SimRobot`]: the simulator behind the [`Robot`] trait, plus the privileged queries the
//! scripted executor and the tests use (object poses, grasp state, fixture openings, predicates).

// Index loops over parallel fixed-size arrays (xyz, six joints) read clearer here.
#![allow(clippy::needless_range_loop)]

use sadp_core::{Action, Observation, Pose, Subgoal, TaskId, check_finite};

use super::camera_feed::{self, Published, Shared, SimCamera, SimCameraConfig};
use super::judge;
use super::object::Part;
use super::world::{SUBSTEP_DT, World};
use sadp_robot::camera::{Camera, CameraFrame, PinholeCamera, RenderItem};
use sadp_robot::kinematics::{Transform, Ur5eKinematics};
use sadp_robot::{
    ApplyReport, DemoScene, GripperFeedback, ProprioBuilder, Robot, RobotError, RobotStatus,
    ScenePart, SceneSpec, SceneView, SuccessJudge, TargetPointSource,
};

/// Simulator settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimConfig {
    /// Physics substeps per control step (each [`SUBSTEP_DT`] = 10 ms).
    pub substeps: usize,
    /// Largest joint speed (rad/s); the UR5e's is π.
    pub max_joint_speed: f64,
    /// TCP offset from the flange along its z axis (m): the fingertip centre.
    pub tool_length: f64,
    /// Render an RGB-D image with every observation.
    pub render: bool,
    /// Image size of the rendered camera.
    pub image_size: (u32, u32),
}

impl Default for SimConfig {
    fn default() -> Self {
        Self {
            substeps: 10,
            max_joint_speed: std::f64::consts::PI,
            tool_length: 0.15,
            render: false,
            image_size: (128, 128),
        }
    }
}

/// Quaternion (xyzw) of the gripper pointing straight down, rotated `yaw` about world z
/// (fingers close along world y at yaw 0).
pub fn gripper_down(yaw: f64) -> [f64; 4] {
    let (s, c) = (yaw / 2.0).sin_cos();
    // Rz(yaw) * Rx(pi)
    [c, s, 0.0, 0.0]
}

/// The simulated UR5e tabletop (robot kind `"sim"`).
pub struct SimRobot {
    config: SimConfig,
    world: World,
    scene: SceneSpec,
    targets: Vec<usize>,
    time: f64,
    proprio: ProprioBuilder,
    status: RobotStatus,
    camera: PinholeCamera,
    /// The target objects' names (as `targets`, for a point source that takes names).
    target_names: Vec<String>,
    /// The world published to the cell's camera ([`SimRobot::cell_camera`]), if it has one.
    feed: Option<Shared>,
    /// Where observations take their target points from instead of the objects' surface
    /// samples ([`SimRobot::with_target_points`]).
    points: Option<Box<dyn TargetPointSource>>,
}

impl SimRobot {
    /// A simulator reset to `PutRubbishInBin`, seed 0.
    pub fn new(config: SimConfig) -> Self {
        let scene = SceneSpec {
            task: TaskId::PutRubbishInBin,
            seed: 0,
        };
        let (w, h) = config.image_size;
        Self {
            world: Self::build(&config, scene),
            config,
            scene,
            targets: Vec::new(),
            time: 0.0,
            proprio: ProprioBuilder::new(),
            status: RobotStatus::Ready,
            camera: PinholeCamera::scene_default(w, h),
            target_names: Vec::new(),
            feed: None,
            points: None,
        }
    }

    /// The cell's camera as a [`Camera`] of its own (a RealSense beside the arm): it sees the
    /// world as of the latest reset or observation, through `config`'s optics, pose and depth
    /// model. Clones see the same world.
    pub fn cell_camera(&mut self, config: SimCameraConfig) -> SimCamera {
        let shared: Shared = self.feed.get_or_insert_with(Default::default).clone();
        self.publish(true);
        SimCamera::new(shared, config)
    }

    /// Observations take their target points from `source` (the perception pipeline on
    /// [`SimRobot::cell_camera`]) instead of the objects' surface samples, as a UR5e's do from
    /// its camera; a failure there (a lost or unpicked target) is the observation's error.
    pub fn with_target_points(mut self, source: Box<dyn TargetPointSource>) -> Self {
        self.points = Some(source);
        self
    }

    /// Publishes the world to the cell's camera, if it has one; `restart` (a reset) starts the
    /// scene's frame count again, so a scene's frames are the same whatever ran before it.
    fn publish(&self, restart: bool) {
        let Some(feed) = &self.feed else { return };
        let items = self.render_items();
        let mut g = camera_feed::lock(feed);
        let frames = if restart { 0 } else { g.frames };
        *g = Published {
            items,
            t: self.time,
            names: self.world.objects.iter().map(|o| o.name).collect(),
            scene_key: camera_feed::splitmix(
                ((self.scene.task as u64) << 48) ^ camera_feed::splitmix(self.scene.seed),
            ),
            frames,
        };
    }

    fn kinematics(config: &SimConfig) -> Ur5eKinematics {
        Ur5eKinematics::new().with_tool(Transform::from_translation([0.0, 0.0, config.tool_length]))
    }

    /// The home joints: TCP at (0.4, 0, 0.3), gripper down, elbow up.
    pub fn home_joints(&self) -> [f64; 6] {
        home(&Self::kinematics(&self.config))
    }

    fn build(config: &SimConfig, scene: SceneSpec) -> World {
        let kin = Self::kinematics(config);
        let mut w = World::new(kin, home(&kin));
        super::scenes::build(&mut w, scene.task, scene.seed);
        w
    }

    /// The scene the simulator is in.
    pub fn scene(&self) -> SceneSpec {
        self.scene
    }

    /// The canonical object names of the current scene (plans' `objects`).
    pub fn scene_objects(&self) -> &'static [&'static str] {
        self.scene.task.scene_objects()
    }

    /// Pose of a named object (its frame: the centre of free objects, the footprint centre on
    /// the table of containers, cabinets and drawers).
    pub fn object_pose(&self, name: &str) -> Option<Pose> {
        judge::index(&self.world, name).map(|i| self.world.objects[i].pose.to_pose())
    }

    /// World axis-aligned bounding box (min, max) of a named object.
    pub fn object_aabb(&self, name: &str) -> Option<([f64; 3], [f64; 3])> {
        judge::index(&self.world, name).map(|i| self.world.objects[i].aabb())
    }

    /// Pose of the drawer handle bar (grasp it from above, gripper yaw 0, pull along −x).
    pub fn handle_pose(&self) -> Option<Pose> {
        self.object_pose("handle")
    }

    /// Name of the object held by the gripper ("handle" when holding the drawer handle).
    pub fn grasped_object(&self) -> Option<&'static str> {
        self.world.grasp.map(|g| self.world.objects[g.object].name)
    }

    /// Drawer opening as a fraction of its travel (0 closed, 1 fully open), if there is one.
    pub fn drawer_opening(&self) -> Option<f64> {
        judge::fixture_fraction(&self.world, "drawer")
    }

    /// Lid opening as a fraction of its range (0 closed, 1 open), if there is one.
    pub fn lid_opening(&self) -> Option<f64> {
        judge::fixture_fraction(&self.world, "lid")
    }

    /// Where to let go of a held object to put it into / onto `name`: the centre of the top of
    /// the bin, box, plate, or of the drawer's exposed interior (None if the drawer is shut).
    pub fn drop_point(&self, name: &str) -> Option<[f64; 3]> {
        let (lo, hi) = if name == "drawer" {
            judge::drawer_opening_aabb(&self.world)?
        } else {
            self.object_aabb(name)?
        };
        Some([(lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0, hi[2]])
    }

    /// Current joints, TCP pose and gripper opening (0 closed … 1 open).
    pub fn joints(&self) -> [f64; 6] {
        self.world.q
    }
    pub fn tcp_pose(&self) -> Pose {
        self.world.tcp().to_pose()
    }
    pub fn gripper_opening(&self) -> f64 {
        self.world.opening
    }

    /// Whether the subgoal's primitive is complete on its target now.
    pub fn primitive_complete(&self, subgoal: &Subgoal) -> bool {
        judge::primitive_complete(&self.world, subgoal)
    }

    /// Whether the scene's task is achieved now.
    pub fn task_success(&self) -> bool {
        judge::task_success(&self.world, self.scene.task)
    }

    /// Turns the RGB-D render on or off for later observations.
    pub fn set_render(&mut self, on: bool) {
        self.config.render = on;
    }

    /// Simulated time (s): control steps × control period.
    pub fn time(&self) -> f64 {
        self.time
    }

    /// Length of one control step (s).
    pub fn control_period(&self) -> f64 {
        self.config.substeps as f64 * SUBSTEP_DT
    }

    /// Every part of every object, posed in the world: (object index, name, pose, part).
    fn posed_parts(&self) -> impl Iterator<Item = (usize, &'static str, Transform, &Part)> {
        self.world.objects.iter().enumerate().flat_map(|(i, o)| {
            o.parts
                .iter()
                .map(move |p| (i, o.name, o.pose.mul(&p.local), p))
        })
    }

    /// The objects' parts as they are now and, when observations carry its image, the camera.
    pub fn scene_view(&self) -> SceneView {
        SceneView {
            parts: self
                .posed_parts()
                .map(|(_, name, pose, p)| ScenePart {
                    object: name.to_owned(),
                    pose,
                    shape: p.shape,
                    colour: p.colour,
                })
                .collect(),
            camera: self.config.render.then_some(self.camera),
        }
    }

    fn render_items(&self) -> Vec<RenderItem> {
        let mut items: Vec<RenderItem> = self
            .posed_parts()
            .map(|(i, _, pose, p)| RenderItem {
                pose,
                inverse: pose.inverse(),
                shape: p.shape,
                colour: p.colour,
                id: 3 + i as u16,
            })
            .collect();
        let tcp = self.world.tcp();
        let half_gap = self.world.gap() / 2.0 + 0.006;
        let parts = [
            ([0.0, 0.0, -0.095], [0.03, 0.05, 0.045]),
            ([0.0, half_gap, -0.023], [0.012, 0.006, 0.025]),
            ([0.0, -half_gap, -0.023], [0.012, 0.006, 0.025]),
            ([0.0, 0.0, -0.19], [0.04, 0.04, 0.04]),
        ];
        for (at, half) in parts {
            let pose = tcp.mul(&Transform::from_translation(at));
            items.push(RenderItem {
                pose,
                inverse: pose.inverse(),
                shape: sadp_robot::Shape::Cuboid { half },
                colour: [90, 90, 100],
                id: 2,
            });
        }
        items
    }

    /// The observation now, with `target_points` as its points.
    fn observe_with(&mut self, target_points: Vec<[f32; 3]>) -> Result<Observation, RobotError> {
        let (rgb, depth) = if self.config.render {
            let f = self.camera.render(&self.render_items(), self.time);
            (Some(f.rgb), Some(f.depth))
        } else {
            (None, None)
        };
        let obs = Observation {
            t: self.time,
            proprio: self.proprio.build(
                self.world.q,
                self.world.tcp().to_pose(),
                self.world.opening,
            ),
            target_points,
            rgb,
            depth,
        };
        obs.validate().map_err(|e| {
            RobotError::Fault(format!("simulator produced an invalid observation: {e}"))
        })?;
        Ok(obs)
    }

    fn target_points(&self) -> Vec<[f32; 3]> {
        let mut out = Vec::new();
        for &i in &self.targets {
            let o = &self.world.objects[i];
            out.extend(o.samples.iter().map(|s| {
                let p = o.pose.transform_point(*s);
                [p[0] as f32, p[1] as f32, p[2] as f32]
            }));
        }
        out
    }
}

impl Default for SimRobot {
    fn default() -> Self {
        Self::new(SimConfig::default())
    }
}

/// Elbow-up home joints for the TCP at (0.4, 0, 0.3) pointing down.
fn home(kin: &Ur5eKinematics) -> [f64; 6] {
    let target = Transform::from_position_quaternion([0.4, 0.0, 0.3], gripper_down(0.0));
    let reference = [0.0, -2.0, 2.0, -1.57, -1.57, 0.0];
    let fallback = [0.0, -1.571, 1.571, -1.571, -1.571, 0.0];
    let Ok(sols) = kin.inverse_all(&target) else {
        return fallback;
    };
    sols.into_iter()
        .filter(|q| kin.link_frames(q)[2].translation[2] > 0.3)
        .map(|q| sadp_robot::kinematics::nearest_equivalent(&q, &reference))
        .min_by(|a, b| {
            let d = |q: &[f64; 6]| {
                q.iter()
                    .zip(reference)
                    .map(|(x, y)| (x - y).powi(2))
                    .sum::<f64>()
            };
            d(a).total_cmp(&d(b))
        })
        .unwrap_or(fallback)
}

impl Robot for SimRobot {
    fn kind(&self) -> &str {
        "sim"
    }

    fn reset(&mut self, scene: SceneSpec) -> Result<Observation, RobotError> {
        self.world = Self::build(&self.config, scene);
        self.scene = scene;
        self.time = 0.0;
        self.proprio.rest();
        self.status = RobotStatus::Ready;
        let names: Vec<String> = self
            .scene_objects()
            .iter()
            .map(|s| (*s).to_owned())
            .collect();
        self.set_target_objects(&names)?;
        self.publish(true);
        if let Some(points) = self.points.as_mut() {
            // The source's world is this one: it forgets what it tracked in the last scene.
            points.reset_scene(scene)?;
            // A camera's points are of the objects named next (the plan's): the reset's own
            // observation carries none, as a UR5e's through its camera.
            return self.observe_with(Vec::new());
        }
        Robot::observe(self)
    }

    fn set_target_objects(&mut self, names: &[String]) -> Result<(), RobotError> {
        let mut idx = Vec::with_capacity(names.len());
        for n in names {
            let i =
                judge::index(&self.world, n).ok_or_else(|| RobotError::UnknownObject(n.clone()))?;
            idx.push(i);
        }
        self.targets = idx;
        self.target_names = names.to_vec();
        Ok(())
    }

    fn observe(&mut self) -> Result<Observation, RobotError> {
        self.publish(false);
        let points = match self.points.as_mut() {
            Some(source) => source.target_points(&self.target_names)?,
            None => self.target_points(),
        };
        self.observe_with(points)
    }

    fn apply(&mut self, action: &Action) -> Result<ApplyReport, RobotError> {
        if let RobotStatus::Stopped { reason } = &self.status {
            return Err(RobotError::NotReady(format!(
                "simulator stopped ({reason}); reset it"
            )));
        }
        check_finite("action", &action.to_array())
            .map_err(|e| RobotError::InvalidAction(e.to_string()))?;
        let mut report = ApplyReport::default();
        let mut gripper = action.gripper;
        if !(0.0..=1.0).contains(&gripper) {
            report
                .clamped
                .push(format!("gripper command {gripper} clamped to [0, 1]"));
            gripper = gripper.clamp(0.0, 1.0);
        }
        let qn = action
            .tcp
            .orientation
            .iter()
            .map(|v| v * v)
            .sum::<f64>()
            .sqrt();
        if qn < 1e-9 {
            return Err(RobotError::InvalidAction(format!(
                "action.tcp.orientation {:?}: quaternion must not be zero",
                action.tcp.orientation
            )));
        }
        let target = Transform::from_pose(&action.tcp);
        let q_goal = self
            .world
            .kin
            .inverse_nearest(&target, &self.world.q)
            .map_err(|e| RobotError::Unreachable(e.to_string()))?;
        let q0 = self.world.q;
        self.proprio.begin_step(q0);
        let max_step = self.config.max_joint_speed * SUBSTEP_DT;
        // Joint-space interpolation spread over the control period (as a servo loop would),
        // each substep also capped by the joint speed limit.
        let n = self.config.substeps.max(1);
        for k in 1..=n {
            let s = k as f64 / n as f64;
            let via: [f64; 6] = std::array::from_fn(|i| q0[i] + (q_goal[i] - q0[i]) * s);
            self.world.substep(&via, max_step, gripper);
        }
        self.time += self.control_period();
        Ok(report)
    }

    fn stop(&mut self) -> Result<(), RobotError> {
        self.proprio.rest();
        self.status = RobotStatus::Stopped {
            reason: "stop requested".into(),
        };
        Ok(())
    }

    fn status(&self) -> RobotStatus {
        self.status.clone()
    }

    /// The simulated fingers' opening, stopped at an object's width while holding.
    fn gripper_feedback(&self) -> GripperFeedback {
        GripperFeedback::Position
    }

    fn scene_view(&self) -> Option<SceneView> {
        Some(SimRobot::scene_view(self))
    }

    fn success_judge(&mut self) -> Option<&mut dyn SuccessJudge> {
        Some(self)
    }

    fn privileged_scene(&self) -> Option<&dyn DemoScene> {
        Some(self)
    }

    fn points_source(&self) -> &str {
        self.points.as_ref().map_or("truth", |p| p.points_source())
    }
}

impl Camera for SimRobot {
    fn capture(&mut self) -> Result<CameraFrame, RobotError> {
        Ok(self.camera.render(&self.render_items(), self.time))
    }
}

/// The simulator's task predicate, as the one judge of generation, eval and the emulator.
impl SuccessJudge for SimRobot {
    fn task_success(&mut self) -> Result<Option<bool>, RobotError> {
        Ok(Some(SimRobot::task_success(self)))
    }
    fn subgoal_complete(&mut self, subgoal: &Subgoal) -> Result<Option<bool>, RobotError> {
        Ok(Some(SimRobot::primitive_complete(self, subgoal)))
    }
    fn gripper_opening(&mut self) -> Result<Option<f64>, RobotError> {
        Ok(Some(SimRobot::gripper_opening(self)))
    }
}

/// The scripted executor's privileged view of the simulated scene.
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
}
