//! Waypoint helpers for the simulator tests: straight-line TCP moves with the gripper down.
#![allow(dead_code, clippy::unwrap_used)]

use sadp_core::{Action, Pose, TaskId};
use sadp_robot::{Robot, SceneSpec};
use sadp_sim::{SimRobot, gripper_down};

/// Largest TCP step per control step of the scripted moves (m).
pub(crate) const STEP: f64 = 0.025;

pub(crate) struct Script {
    pub(crate) sim: SimRobot,
    pub(crate) gripper: f64,
    pub(crate) steps: usize,
}

impl Script {
    pub(crate) fn new(task: TaskId, seed: u64) -> Self {
        let mut sim = SimRobot::default();
        sim.reset(SceneSpec { task, seed }).unwrap();
        Self {
            sim,
            gripper: 1.0,
            steps: 0,
        }
    }

    pub(crate) fn pos(&self, name: &str) -> [f64; 3] {
        self.sim.object_pose(name).unwrap().position
    }

    pub(crate) fn tcp(&self) -> [f64; 3] {
        self.sim.tcp_pose().position
    }

    fn act(&mut self, p: [f64; 3]) {
        let a = Action::new(Pose::new(p, gripper_down(0.0)).unwrap(), self.gripper).unwrap();
        let report = self.sim.apply(&a).unwrap();
        assert!(report.clamped.is_empty(), "{report:?}");
        self.steps += 1;
    }

    /// Moves the TCP in a straight line to `p` and settles there.
    pub(crate) fn go(&mut self, p: [f64; 3]) {
        let start = self.tcp();
        let d: [f64; 3] = std::array::from_fn(|i| p[i] - start[i]);
        let len = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        let n = (len / STEP).ceil().max(1.0) as usize;
        for k in 1..=n {
            let s = k as f64 / n as f64;
            self.act(std::array::from_fn(|i| start[i] + d[i] * s));
        }
        for _ in 0..2 {
            self.act(p);
        }
        let e = self.tcp();
        let err = (0..3).map(|i| (e[i] - p[i]).abs()).fold(0.0, f64::max);
        assert!(err < 2e-3, "TCP {e:?} did not reach {p:?}");
    }

    /// Moves by `d` from the current TCP.
    pub(crate) fn rel(&mut self, d: [f64; 3]) {
        let t = self.tcp();
        self.go(std::array::from_fn(|i| t[i] + d[i]));
    }

    /// Sets the gripper and holds still for a few steps.
    pub(crate) fn grip(&mut self, g: f64) {
        self.gripper = g;
        let t = self.tcp();
        for _ in 0..4 {
            self.act(t);
        }
    }

    /// Holds still (objects settle).
    pub(crate) fn wait(&mut self, steps: usize) {
        let t = self.tcp();
        for _ in 0..steps {
            self.act(t);
        }
    }

    /// Grasps the object `name` from above at its centre (+ `dz`), then lifts to `lift_z`.
    pub(crate) fn pick(&mut self, name: &str, dz: f64, lift_z: f64) {
        let p = self.pos(name);
        self.go([p[0], p[1], lift_z.max(p[2] + 0.1)]);
        self.go([p[0], p[1], p[2] + dz]);
        self.grip(0.0);
        assert_eq!(self.sim.grasped_object(), Some(name), "grasp {name}");
        self.go([p[0], p[1], lift_z]);
    }

    pub(crate) fn success(&self) -> bool {
        self.sim.task_success()
    }
}
