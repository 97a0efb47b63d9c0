//! `--robot sim` configured from the environment: `SADP_SIM_POINTS` says where the simulator's
//! observations take their target points from (docs/OPERATOR.md, "Target points on the
//! simulator"). `truth` (the default): every surface sample of the named objects, seen or not.
//! `camera`: the cell's simulated D435 (640 × 480, its eye-to-hand pose, the D435 depth model:
//! noise growing with the square of the distance, dropout at depth edges) through the same
//! perception pipeline a UR5e's camera goes through, the clusters picked by
//! [`sadp_perception::ObjectIdSegmenter`] — a stand-in for a segmentation service that reads the simulator's
//! per-pixel object ids. `camera:ideal`: the same camera and pipeline without the depth model
//! (visible surfaces only, exact depth). Episodes record which (`points_source`).

use sadp_perception::{PerceptionHandle, simulated_camera_points};
use sadp_sim::SimRobot;

use super::ur5e::ConfigError;

/// The variable, its values and what each means (one definition: the parser, `--help` and the
/// refusal name these).
pub(crate) const SIM_POINTS_VAR: &str = "SADP_SIM_POINTS";
const VALUES: &str = "truth, camera or camera:ideal";

/// Where the simulator's target points come from (`SADP_SIM_POINTS`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum SimPoints {
    /// The objects' surface samples (ground truth, occlusion-free).
    Truth,
    /// The simulated D435 with its depth model, through perception.
    Camera,
    /// The simulated camera without the depth model, through perception.
    CameraIdeal,
}

impl SimPoints {
    /// The value as written and as episodes record it (`points_source`).
    pub(crate) fn name(self) -> &'static str {
        match self {
            Self::Truth => "truth",
            Self::Camera => "camera",
            Self::CameraIdeal => "camera:ideal",
        }
    }

    /// Parses `SADP_SIM_POINTS` as `var` reads it (unset: `truth`); any other value is refused
    /// in one line naming the allowed ones.
    pub(crate) fn from_vars(var: impl Fn(&str) -> Option<String>) -> Result<Self, ConfigError> {
        match var(SIM_POINTS_VAR).as_deref() {
            None | Some("truth") => Ok(Self::Truth),
            Some("camera") => Ok(Self::Camera),
            Some("camera:ideal") => Ok(Self::CameraIdeal),
            Some(other) => Err(ConfigError::new(format!(
                "{SIM_POINTS_VAR}={other:?}: expected {VALUES}"
            ))),
        }
    }

    /// Refuses the variable for a backend other than the simulator, which would not read it.
    pub(crate) fn refuse_for(
        backend: &str,
        var: impl Fn(&str) -> Option<String>,
    ) -> Result<(), ConfigError> {
        match var(SIM_POINTS_VAR) {
            None => Ok(()),
            Some(v) => Err(ConfigError::new(format!(
                "{SIM_POINTS_VAR}={v:?} is the simulator's (--robot sim); --robot {backend} \
                 does not read it{}",
                if backend == "ur5e" {
                    " (its target points: SADP_UR_POINTS)"
                } else {
                    ""
                }
            ))),
        }
    }
}

/// `robot` (the factory's simulator) taking its target points as `points` says, with the
/// handle of its perception pipeline when a camera gives them.
pub(crate) fn with_points(
    mut robot: SimRobot,
    points: SimPoints,
) -> Result<(SimRobot, Option<PerceptionHandle>), ConfigError> {
    let noisy = match points {
        SimPoints::Truth => return Ok((robot, None)),
        SimPoints::Camera => true,
        SimPoints::CameraIdeal => false,
    };
    let camera = robot.cell_camera(sadp_sim::SimCameraConfig::d435(noisy));
    // The pipeline is placed by the camera's pose as a calibration file tied to its serial would
    // give it (a real cell's SADP_CAMERA_CALIBRATION), not by the frames.
    let base_t_camera = camera.config().camera.extrinsics;
    let ids = camera.clone();
    let clock = camera.clock();
    let source = simulated_camera_points(
        Box::new(camera),
        base_t_camera,
        clock,
        Box::new(move |name| ids.object_id(name)),
    )
    .map_err(|e| ConfigError::new(format!("{SIM_POINTS_VAR}={}: {e}", points.name())))?
    .with_points_source(points.name());
    let handle = source.handle();
    Ok((robot.with_target_points(Box::new(source)), Some(handle)))
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use sadp_core::{Action, Observation, Subgoal, TaskId};
    use sadp_robot::kinematics::Transform;
    use sadp_robot::{DemoScene, Robot, SceneSpec, Shape, SuccessJudge};

    /// Distance (m) from `p` (world) to the surface of `shape` posed at `pose`.
    fn surface_distance(shape: &Shape, pose: &Transform, p: [f32; 3]) -> f64 {
        let l = pose.inverse().transform_point(p.map(f64::from));
        let (q, dims): ([f64; 3], usize) = match *shape {
            Shape::Cuboid { half } => ([0, 1, 2].map(|i| l[i].abs() - half[i]), 3),
            Shape::Cylinder {
                radius,
                half_height,
            } => (
                [l[0].hypot(l[1]) - radius, l[2].abs() - half_height, 0.0],
                2,
            ),
        };
        let q = &q[..dims];
        let outside = q.iter().map(|v| v.max(0.0).powi(2)).sum::<f64>().sqrt();
        let inside = q.iter().copied().fold(f64::NEG_INFINITY, f64::max).min(0.0);
        (outside + inside).abs()
    }

    /// The simulator under the scripted executor, measuring every observation's target points
    /// against the named objects' true surfaces (the scene as it is at that observation).
    struct Measured {
        robot: SimRobot,
        objects: Vec<String>,
        /// Per observation: each point's distance to the nearest named object's surface (m).
        frames: Vec<Vec<f64>>,
    }

    impl SuccessJudge for Measured {
        fn task_success(&mut self) -> Result<Option<bool>, sadp_robot::RobotError> {
            Ok(Some(self.robot.task_success()))
        }
    }

    impl DemoScene for Measured {
        fn observe(&mut self) -> Result<Observation, String> {
            let obs = Robot::observe(&mut self.robot).map_err(|e| e.to_string())?;
            let view = self.robot.scene_view();
            let parts: Vec<_> = view
                .parts
                .iter()
                .filter(|p| self.objects.contains(&p.object))
                .collect();
            let d = obs
                .target_points
                .iter()
                .map(|&p| {
                    parts
                        .iter()
                        .map(|part| surface_distance(&part.shape, &part.pose, p))
                        .fold(f64::INFINITY, f64::min)
                })
                .collect();
            self.frames.push(d);
            Ok(obs)
        }
        fn apply(&mut self, action: &Action) -> Result<(), String> {
            Robot::apply(&mut self.robot, action)
                .map(|_| ())
                .map_err(|e| e.to_string())
        }
        fn object_aabb(&self, name: &str) -> Option<([f64; 3], [f64; 3])> {
            self.robot.object_aabb(name)
        }
        fn drop_point(&self, name: &str) -> Option<[f64; 3]> {
            self.robot.drop_point(name)
        }
        fn drawer_opening(&self) -> Option<f64> {
            self.robot.drawer_opening()
        }
        fn primitive_complete(&self, subgoal: &Subgoal) -> bool {
            self.robot.primitive_complete(subgoal)
        }
    }

    fn quantile(d: &[f64], q: f64) -> f64 {
        let mut v = d.to_vec();
        v.sort_by(f64::total_cmp);
        v[((v.len() - 1) as f64 * q).round() as usize]
    }

    /// A scripted demonstration of `task` on `points`: the measured frames and the success.
    fn scripted_episode(task: TaskId, seed: u64, points: SimPoints) -> (Measured, bool) {
        let (mut robot, handle) = with_points(crate::robots::sim(), points).unwrap();
        assert!(
            handle.is_some(),
            "a camera pipeline to list and pick through"
        );
        assert_eq!(robot.points_source(), points.name());
        robot.reset(SceneSpec { task, seed }).unwrap();
        let plan = sadp_planner::plan_for_task(task, "").unwrap();
        robot.set_target_objects(&plan.objects).unwrap();
        let mut scene = Measured {
            robot,
            objects: plan.objects.clone(),
            frames: Vec::new(),
        };
        let config = sadp_executor::ExecutorConfig {
            seed,
            ..sadp_executor::ExecutorConfig::default()
        };
        let demo = sadp_executor::execute(&mut scene, &plan, &config).unwrap();
        for step in &demo.steps {
            assert_eq!(step.observation.target_points.len(), 512, "FPS to 512");
        }
        (scene, demo.success)
    }

    #[test]
    fn a_scripted_episode_on_camera_points_sees_the_named_objects_surfaces() {
        let task = TaskId::PutRubbishInBin;
        let (ideal, ok) = scripted_episode(task, 3, SimPoints::CameraIdeal);
        assert!(ok, "the scripted demonstration succeeds on camera points");
        let (noisy, ok) = scripted_episode(task, 3, SimPoints::Camera);
        assert!(ok, "and on noisy camera points");
        let report = |m: &Measured, k: usize| {
            let d = &m.frames[k];
            (quantile(d, 0.5), quantile(d, 0.95), quantile(d, 1.0))
        };
        for (name, m) in [("ideal", &ideal), ("noisy", &noisy)] {
            let (med, p95, max) = report(m, 0);
            eprintln!(
                "{name}: first frame median {:.2} mm, 95 % {:.2} mm, max {:.2} mm; {} frames",
                med * 1e3,
                p95 * 1e3,
                max * 1e3,
                m.frames.len()
            );
            let medians: Vec<f64> = m.frames.iter().map(|d| quantile(d, 0.5)).collect();
            let p95s: Vec<f64> = m.frames.iter().map(|d| quantile(d, 0.95)).collect();
            eprintln!(
                "{name}: per-frame median over the episode: median {:.2} mm, worst {:.2} mm; 95 %: median {:.2} mm, worst {:.2} mm",
                quantile(&medians, 0.5) * 1e3,
                quantile(&medians, 1.0) * 1e3,
                quantile(&p95s, 0.5) * 1e3,
                quantile(&p95s, 1.0) * 1e3,
            );
        }
        // The arm at home: every point of the ideal camera on a named object's surface, the
        // noisy camera's within a few mm (the depth model's RMS is 2–5 mm at 0.7–1.1 m).
        let (_, _, max) = report(&ideal, 0);
        assert!(max < 1e-3, "ideal camera: a point {:.2} mm off", max * 1e3);
        let (med, p95, _) = report(&noisy, 0);
        assert!(med < 3e-3 && p95 < 10e-3, "noisy: {med} / {p95}");
        // Through the whole episode (grasp, carry, release: the gripper's points join the
        // rubbish's cluster while it holds it) most points stay on the objects' surfaces.
        for (name, m) in [("ideal", &ideal), ("noisy", &noisy)] {
            for (k, d) in m.frames.iter().enumerate() {
                let med = quantile(d, 0.5);
                assert!(med < 5e-3, "{name} frame {k}: median {:.2} mm", med * 1e3);
            }
        }
    }

    fn points(v: Option<&'static str>) -> Result<SimPoints, ConfigError> {
        SimPoints::from_vars(move |k| (k == SIM_POINTS_VAR).then(|| v.map(str::to_owned))?)
    }

    #[test]
    fn the_points_variable_takes_three_values_and_refuses_others_in_one_line() {
        assert_eq!(points(None).unwrap(), SimPoints::Truth);
        for p in [SimPoints::Truth, SimPoints::Camera, SimPoints::CameraIdeal] {
            assert_eq!(points(Some(p.name())).unwrap(), p);
        }
        let err = points(Some("realsense")).unwrap_err().to_string();
        assert_eq!(
            err,
            "SADP_SIM_POINTS=\"realsense\": expected truth, camera or camera:ideal"
        );
        let err = SimPoints::refuse_for("ur5e", |_| Some("camera".into()))
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("SADP_SIM_POINTS=\"camera\"") && err.contains("SADP_UR_POINTS"),
            "{err}"
        );
        assert!(SimPoints::refuse_for("kinematic", |_| None).is_ok());
    }
}
