//! `generate --robot ur5e`: the scripted executor drives the UR5e driver, and its privileged view
//! of the scene (object boxes, drop points, the drawer, subgoal predicates, the task judge) is
//! `sadp-ursim --scene`'s embedded simulator over the control channel. A real table has no such
//! view: on a real arm demonstrations are recorded by teleop, and this refuses in one line.

use std::sync::Mutex;

use anyhow::{Context, bail};

use sadp_core::{Action, Observation, Subgoal};
use sadp_robot::{DemoScene, Robot, RobotError, SceneSpec, SuccessJudge};
use sadp_ursim::RemoteScenePoints;

use crate::robots::RobotKind;
use crate::wiring::ur5e::PointsFrom;

/// The robot `generate` runs the executor on: the simulator, or the UR5e driver with the
/// emulator's privileged scene.
pub(crate) enum GenerateRobot {
    Sim(Box<sadp_robot::Limited<sadp_sim::SimRobot>>),
    Arm(ArmScene),
}

impl GenerateRobot {
    /// Opens `--robot`'s backend for generation (one line when it cannot generate).
    pub(crate) fn open(kind: RobotKind) -> anyhow::Result<Self> {
        match kind {
            RobotKind::Sim => Ok(Self::Sim(Box::new(crate::robots::limited_sim()?))),
            RobotKind::Ur5e => ArmScene::connect().map(Self::Arm),
            RobotKind::Kinematic => bail!(
                "generate --robot kinematic: the stand-in has no objects to manipulate (use \
                 --robot sim, or --robot ur5e against sadp-ursim --scene)"
            ),
        }
    }

    /// `sim` or `ur5e` (the episodes' robot kind).
    pub(crate) fn kind(&self) -> &'static str {
        match self {
            Self::Sim(_) => "sim",
            Self::Arm(_) => "ur5e",
        }
    }

    /// Where the observations' target points come from (the episodes' `points_source`).
    pub(crate) fn points_source(&self) -> String {
        match self {
            Self::Sim(s) => s.points_source().to_owned(),
            Self::Arm(a) => a.robot.points_source().to_owned(),
        }
    }

    /// Resets the scene for an attempt and targets the plan's objects.
    pub(crate) fn reset(&mut self, scene: SceneSpec, objects: &[String]) -> anyhow::Result<()> {
        let robot: &mut dyn Robot = match self {
            Self::Sim(s) => s.as_mut(),
            Self::Arm(a) => a.robot.as_mut(),
        };
        robot.reset(scene)?;
        robot.set_target_objects(objects)?;
        Ok(())
    }

    /// The scene the executor runs in.
    pub(crate) fn demo_scene(&mut self) -> &mut dyn DemoScene {
        match self {
            Self::Sim(s) => s.as_mut(),
            Self::Arm(a) => a,
        }
    }

    /// The first failed privileged query of the last attempt, if any (the arm's scene answers
    /// over a connection that can fail; the executor sees "no answer").
    pub(crate) fn take_error(&mut self) -> Option<String> {
        match self {
            Self::Sim(_) => None,
            Self::Arm(a) => a.error.get_mut().ok().and_then(Option::take),
        }
    }
}

/// The UR5e driver plus `sadp-ursim --scene`'s privileged view over its control channel.
pub(crate) struct ArmScene {
    robot: Box<dyn Robot>,
    scene: RemoteScenePoints,
    error: Mutex<Option<String>>,
}

impl ArmScene {
    fn connect() -> anyhow::Result<Self> {
        let (cfg, base, points) = crate::wiring::ur5e::from_vars(|k| std::env::var(k).ok())?;
        if points != PointsFrom::Ursim {
            bail!(
                "generate --robot ur5e needs the scene's object geometry, which only sadp-ursim \
                 --scene serves (SADP_UR_POINTS=ursim); on a real arm record demonstrations by \
                 teleop (Teleop screen)"
            );
        }
        let control = std::net::SocketAddr::new(cfg.host, base.wrapping_add(6));
        let robot = crate::robots::connect(RobotKind::Ur5e)
            .context("--robot ur5e")?
            .robot;
        Ok(Self {
            robot,
            scene: RemoteScenePoints::new(control, cfg.connect_timeout),
            error: Mutex::new(None),
        })
    }

    /// A query's answer, or `None` with its error kept (the first of the attempt).
    fn ask<T>(&self, r: Result<T, RobotError>) -> Option<T> {
        match r {
            Ok(v) => Some(v),
            Err(e) => {
                let mut g = self.error.lock().unwrap_or_else(|e| e.into_inner());
                g.get_or_insert_with(|| e.to_string());
                None
            }
        }
    }
}

impl SuccessJudge for ArmScene {
    fn task_success(&mut self) -> Result<Option<bool>, RobotError> {
        self.scene.task_success()
    }
}

impl DemoScene for ArmScene {
    fn observe(&mut self) -> Result<Observation, String> {
        self.robot.observe().map_err(|e| e.to_string())
    }
    fn apply(&mut self, action: &Action) -> Result<(), String> {
        self.robot
            .apply(action)
            .map(|_| ())
            .map_err(|e| e.to_string())
    }
    fn object_aabb(&self, name: &str) -> Option<([f64; 3], [f64; 3])> {
        self.ask(self.scene.object_aabb(name)).flatten()
    }
    fn drop_point(&self, name: &str) -> Option<[f64; 3]> {
        self.ask(self.scene.drop_point(name)).flatten()
    }
    fn drawer_opening(&self) -> Option<f64> {
        self.ask(self.scene.drawer_opening()).flatten()
    }
    fn primitive_complete(&self, subgoal: &Subgoal) -> bool {
        self.ask(self.scene.primitive_complete(subgoal))
            .unwrap_or(false)
    }
}
