//! Safety limits as a decorator over any [`Robot`] (openrr-style): the commanded TCP position is
//! clamped into a workspace box and its step limited to a maximum TCP speed; every clamp is
//! reported in [`ApplyReport::clamped`].

// Index loops over parallel fixed-size arrays (xyz, six joints) read clearer here.
#![allow(clippy::needless_range_loop)]

use sadp_core::{Action, Observation};

use sadp_core::Subgoal;

use crate::{
    ApplyReport, DemoScene, Recovery, Robot, RobotError, RobotStatus, SceneSpec, SceneView,
    StopHandle, SuccessJudge,
};

/// Workspace box and speed limit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    /// Lower corner of the allowed TCP positions (m, base frame).
    pub min: [f64; 3],
    /// Upper corner.
    pub max: [f64; 3],
    /// Largest TCP speed (m/s).
    pub max_tcp_speed: f64,
    /// Control period (s) used to turn the speed into a step length.
    pub period: f64,
}

impl Default for Limits {
    /// The simulator's table workspace, 0.5 m/s at 10 Hz.
    fn default() -> Self {
        Self {
            min: [0.15, -0.5, 0.0],
            max: [0.85, 0.5, 0.6],
            max_tcp_speed: 0.5,
            period: 0.1,
        }
    }
}

impl Limits {
    /// A workspace box whose TCP step per control period is at most `max_step` (m).
    pub fn with_max_step(min: [f64; 3], max: [f64; 3], max_step: f64) -> Self {
        let period = crate::CONTROL_PERIOD;
        Self {
            min,
            max,
            max_tcp_speed: max_step / period,
            period,
        }
    }

    /// The largest TCP step one action may command (m).
    pub fn max_step(&self) -> f64 {
        self.max_tcp_speed * self.period
    }
}

/// A robot whose actions pass through [`Limits`] first.
pub struct Limited<R: Robot> {
    inner: R,
    limits: Limits,
    last_tcp: Option<[f64; 3]>,
}

impl<R: Robot> Limited<R> {
    pub fn new(inner: R, limits: Limits) -> Self {
        Self {
            inner,
            limits,
            last_tcp: None,
        }
    }

    /// The wrapped robot.
    pub fn inner(&self) -> &R {
        &self.inner
    }

    /// The wrapped robot, mutably (privileged simulator queries).
    pub fn inner_mut(&mut self) -> &mut R {
        &mut self.inner
    }

    pub fn limits(&self) -> &Limits {
        &self.limits
    }

    /// Returns the action after clamping, with a note per clamp.
    pub fn clamp(&self, action: &Action, notes: &mut Vec<String>) -> Action {
        let mut a = *action;
        let axes = ["x", "y", "z"];
        for i in 0..3 {
            let v = a.tcp.position[i];
            let c = v.clamp(self.limits.min[i], self.limits.max[i]);
            if c != v {
                notes.push(format!(
                    "tcp.{} {v:.4} m clamped to workspace [{}, {}]",
                    axes[i], self.limits.min[i], self.limits.max[i]
                ));
                a.tcp.position[i] = c;
            }
        }
        if let Some(last) = self.last_tcp {
            let d: [f64; 3] = std::array::from_fn(|i| a.tcp.position[i] - last[i]);
            let len = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
            let max = self.limits.max_tcp_speed * self.limits.period;
            if len > max && len.is_finite() {
                let s = max / len;
                for i in 0..3 {
                    a.tcp.position[i] = last[i] + d[i] * s;
                }
                notes.push(format!(
                    "tcp step {len:.4} m limited to {max:.4} m ({} m/s)",
                    self.limits.max_tcp_speed
                ));
            }
        }
        a
    }
}

impl<R: Robot> Robot for Limited<R> {
    fn kind(&self) -> &str {
        self.inner.kind()
    }

    fn reset(&mut self, scene: SceneSpec) -> Result<Observation, RobotError> {
        let obs = self.inner.reset(scene)?;
        self.last_tcp = Some(obs.proprio.tcp.position);
        Ok(obs)
    }

    fn set_target_objects(&mut self, names: &[String]) -> Result<(), RobotError> {
        self.inner.set_target_objects(names)
    }

    fn observe(&mut self) -> Result<Observation, RobotError> {
        let obs = self.inner.observe()?;
        self.last_tcp = Some(obs.proprio.tcp.position);
        Ok(obs)
    }

    fn apply(&mut self, action: &Action) -> Result<ApplyReport, RobotError> {
        if action.to_array().iter().any(|v| !v.is_finite()) {
            return Err(RobotError::InvalidAction(format!(
                "action {:?} has a non-finite value",
                action.to_array()
            )));
        }
        let mut notes = Vec::new();
        let clamped = self.clamp(action, &mut notes);
        let mut report = self.inner.apply(&clamped)?;
        self.last_tcp = Some(clamped.tcp.position);
        notes.append(&mut report.clamped);
        report.clamped = notes;
        Ok(report)
    }

    fn stop(&mut self) -> Result<(), RobotError> {
        self.inner.stop()
    }

    fn status(&self) -> RobotStatus {
        self.inner.status()
    }

    fn gripper_feedback(&self) -> crate::GripperFeedback {
        self.inner.gripper_feedback()
    }

    fn stop_handle(&self) -> Option<std::sync::Arc<dyn StopHandle>> {
        self.inner.stop_handle()
    }

    fn recover(&mut self, recovery: Recovery) -> Result<(), RobotError> {
        self.inner.recover(recovery)
    }

    fn scene_view(&self) -> Option<SceneView> {
        self.inner.scene_view()
    }

    fn success_judge(&mut self) -> Option<&mut dyn SuccessJudge> {
        self.inner.success_judge()
    }

    fn privileged_scene(&self) -> Option<&dyn DemoScene> {
        self.inner.privileged_scene()
    }

    fn points_source(&self) -> &str {
        self.inner.points_source()
    }
}

impl<R: Robot + SuccessJudge> SuccessJudge for Limited<R> {
    fn task_success(&mut self) -> Result<Option<bool>, RobotError> {
        SuccessJudge::task_success(&mut self.inner)
    }
    fn subgoal_complete(&mut self, subgoal: &Subgoal) -> Result<Option<bool>, RobotError> {
        SuccessJudge::subgoal_complete(&mut self.inner, subgoal)
    }
    fn gripper_opening(&mut self) -> Result<Option<f64>, RobotError> {
        SuccessJudge::gripper_opening(&mut self.inner)
    }
}

/// The scripted executor's privileged scene, with its actions through the same limits as a
/// policy's (a clamp is not an error: the executor sees where the arm went).
impl<R: Robot + DemoScene> DemoScene for Limited<R> {
    fn observe(&mut self) -> Result<Observation, String> {
        Robot::observe(self).map_err(|e| e.to_string())
    }
    fn apply(&mut self, action: &Action) -> Result<(), String> {
        Robot::apply(self, action)
            .map(|_| ())
            .map_err(|e| e.to_string())
    }
    fn object_aabb(&self, name: &str) -> Option<([f64; 3], [f64; 3])> {
        self.inner.object_aabb(name)
    }
    fn drop_point(&self, name: &str) -> Option<[f64; 3]> {
        self.inner.drop_point(name)
    }
    fn drawer_opening(&self) -> Option<f64> {
        self.inner.drawer_opening()
    }
    fn primitive_complete(&self, subgoal: &Subgoal) -> bool {
        self.inner.primitive_complete(subgoal)
    }
}
