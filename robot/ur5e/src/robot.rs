//! [`Ur5eRobot`]: the [`Robot`] trait over RTDE + dashboard + the servo program, with the safety
//! gate on every command, client-side workspace and speed limits, and recovery from protective
//! stops, dropped connections and late packages.

use std::net::{IpAddr, Ipv4Addr, SocketAddr};
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use sadp_core::{Action, Observation, Pose};

use sadp_robot::kinematics::{axis_angle_to_quaternion, quaternion_to_axis_angle};
use sadp_robot::{
    ApplyReport, GripperFeedback, ProprioBuilder, Recovery, Robot, RobotError, RobotStatus,
    SceneSpec, StopHandle, SuccessJudge, TargetPointSource,
};

use super::dashboard::{DashboardClient, DashboardError};
use super::gripper::{
    DigitalOutputGripper, GripperAdapter, GripperConfig, NoRtdeGripper, RobotiqGripper,
};
use super::link::{self, Command, Link, LinkConfig};
use super::rtde_client::{RtdeClient, RtdeError};
use super::safety::{ArmState, Workspace, gate};
use super::script;
use super::stop::Ur5eStop;

/// The controller's ports (the real UR ones by default).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Ur5ePorts {
    pub dashboard: u16,
    pub script: u16,
    pub rtde: u16,
    /// The Robotiq URCap's ASCII server (63352 on a controller).
    pub gripper: u16,
}

impl Ur5ePorts {
    /// The ports of `sadp-ursim --port-base B` (B = 29999 gives the real controller's).
    pub fn from_base(base: u16) -> Self {
        Self {
            dashboard: base,
            script: base.saturating_add(4),
            rtde: base.saturating_add(5),
            gripper: if base == 29999 {
                63352
            } else {
                base.saturating_add(7)
            },
        }
    }
}

impl Default for Ur5ePorts {
    fn default() -> Self {
        Self {
            dashboard: 29999,
            script: 30003,
            rtde: 30004,
            gripper: 63352,
        }
    }
}

/// How to reach and drive the arm.
#[derive(Debug, Clone, PartialEq)]
pub struct Ur5eConfig {
    pub host: IpAddr,
    pub ports: Ur5ePorts,
    /// RTDE output frequency (≤ 500 Hz on e-Series).
    pub frequency: f64,
    /// servoj lookahead time (0.03–0.2 s) and gain (100–2000).
    pub lookahead: f64,
    pub gain: f64,
    /// Client-side TCP speed limit for servo targets (m/s) and rotation limit (rad/s).
    pub max_tcp_speed: f64,
    pub max_rot_speed: f64,
    /// The largest TCP step one `apply` commands (m): a farther target is clamped onto the way
    /// there and the clamp reported, never turned into an unsupervised long move. Default 0.04 m:
    /// the scripted demonstrations' largest step (0.024 m) + 50 %, rounded up.
    pub max_step: f64,
    /// moveJ (`reset`, homing) speed (rad/s) and acceleration (rad/s²).
    pub move_speed: f64,
    pub move_accel: f64,
    pub workspace: Workspace,
    /// `apply` returns once the TCP is within this distance (m) of the target, or within
    /// [`NEAR_TARGET`] of it with the joints at rest ([`AT_REST_QD`]) …
    pub settle_tolerance: f64,
    /// … or after this long (then the report says so).
    pub apply_timeout: Duration,
    pub connect_timeout: Duration,
    /// No RTDE package for this long is a "late packages" fault.
    pub late_after: Duration,
    /// How long recovery keeps asking to unlock a protective stop.
    pub unlock_timeout: Duration,
    /// Power on and release the brakes on connect (and on recovery) if the arm is off. Off by
    /// default: a powered-off arm is refused with one line saying how (`SADP_UR_POWER_ON=1`).
    pub power_on: bool,
    /// Joint positions `reset` moves to (moveJ); `None` leaves the arm where it is.
    pub home_q: Option<[f64; 6]>,
    /// After a gripper command changes, `apply` waits this long in controller time (a
    /// digital-output gripper reports no position; a Robotiq gripper is not waited for: its
    /// opening is observed as it moves, as the simulator's is).
    pub gripper_settle: Duration,
    /// The gripper the cell has.
    pub gripper: GripperConfig,
    /// One `apply` lasts at least this long in controller time (the observation contract's
    /// control period, as a simulator step does), so that the gripper and the arm move as far
    /// per step as in the simulator.
    pub min_step: Duration,
}

impl Default for Ur5eConfig {
    fn default() -> Self {
        Self {
            host: IpAddr::V4(Ipv4Addr::LOCALHOST),
            ports: Ur5ePorts::default(),
            frequency: 500.0,
            lookahead: 0.1,
            gain: 300.0,
            max_tcp_speed: 0.25,
            max_rot_speed: 1.0,
            max_step: 0.04,
            move_speed: 0.25,
            move_accel: 1.2,
            workspace: Workspace::default(),
            // 0.05 mm: a step that stops short moves the joints less than the simulator's (which
            // reaches its target), the contract's joint velocities come out lower, and a policy
            // reading them commands shorter steps still (PutItemInDrawer through sadp-ursim: 0 / 40
            // at 1 mm; docs/RESULTS.md). A servo that rests within 1 mm also ends the step
            // ([`AT_REST_QD`]), so a real arm's steady-state error never waits for the timeout.
            settle_tolerance: 0.000_05,
            apply_timeout: Duration::from_secs(5),
            connect_timeout: Duration::from_secs(2),
            late_after: Duration::from_millis(100),
            unlock_timeout: Duration::from_secs(10),
            power_on: false,
            home_q: Some(sadp_robot::kinematics::HOME_Q),
            gripper_settle: Duration::from_millis(900),
            gripper: GripperConfig::default(),
            min_step: Duration::from_secs_f64(sadp_robot::CONTROL_PERIOD),
        }
    }
}

/// A UR5e (or `sadp-ursim`) driven over its real interfaces.
pub struct Ur5eRobot {
    config: Ur5eConfig,
    dashboard: DashboardClient,
    link: Arc<Link>,
    thread: Option<JoinHandle<()>>,
    gripper: DigitalOutputGripper,
    robotiq: Option<RobotiqGripper>,
    proprio: ProprioBuilder,
    points: Option<Box<dyn TargetPointSource>>,
    objects: Vec<String>,
    stop: Arc<Ur5eStop>,
    seq: i32,
    polyscope: String,
}

impl std::fmt::Debug for Ur5eRobot {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Ur5eRobot")
            .field("config", &self.config)
            .field("polyscope", &self.polyscope)
            .finish_non_exhaustive()
    }
}

fn dash_err(e: DashboardError) -> RobotError {
    match e {
        DashboardError::Io {
            endpoint, reason, ..
        } => RobotError::Connection { endpoint, reason },
        other => RobotError::NotReady(other.to_string()),
    }
}

fn rtde_err(e: RtdeError) -> RobotError {
    RobotError::Connection {
        endpoint: "RTDE".into(),
        reason: e.to_string(),
    }
}

fn pose_to_wire(p: &Pose) -> [f64; 6] {
    let rv = quaternion_to_axis_angle(p.orientation);
    [
        p.position[0],
        p.position[1],
        p.position[2],
        rv[0],
        rv[1],
        rv[2],
    ]
}

fn wire_to_pose(p: &[f64; 6]) -> Pose {
    Pose {
        position: [p[0], p[1], p[2]],
        orientation: sadp_core::rotation::canonical_quaternion(axis_angle_to_quaternion([
            p[3], p[4], p[5],
        ])),
    }
}

/// A servo step also ends within this distance (m) of its target once every joint is slower
/// than [`AT_REST_QD`] (rad/s): the arm has stopped where it will stay.
pub(crate) const NEAR_TARGET: f64 = 0.001;
pub(crate) const AT_REST_QD: f64 = 0.002;

/// Why a stopped robot refuses to move.
const STOPPED: &str = "stopped by the operator; recover before moving again";

fn distance(a: &[f64; 6], b: &[f64; 6]) -> f64 {
    (0..3).map(|i| (a[i] - b[i]).powi(2)).sum::<f64>().sqrt()
}

impl Ur5eRobot {
    /// Connects: dashboard (power on + brake release if asked), RTDE recipes, program upload;
    /// returns once the program runs and holds the current pose.
    pub fn connect(config: Ur5eConfig) -> Result<Self, RobotError> {
        let dash_addr = SocketAddr::new(config.host, config.ports.dashboard);
        let mut dashboard =
            DashboardClient::connect(dash_addr, config.connect_timeout).map_err(dash_err)?;
        let polyscope = dashboard.polyscope_version().map_err(dash_err)?;
        let stop = Arc::new(Ur5eStop::new(dash_addr, config.connect_timeout));
        let pin = match config.gripper {
            GripperConfig::DigitalOutput { pin } => pin,
            GripperConfig::Robotiq => 0,
        };
        let mut robot = Self {
            config,
            dashboard,
            link: Arc::new(Link::new(stop.flag())),
            thread: None,
            gripper: DigitalOutputGripper { pin },
            robotiq: None,
            proprio: ProprioBuilder::new(),
            points: None,
            objects: Vec::new(),
            stop,
            seq: 0,
            polyscope,
        };
        if robot.config.gripper == GripperConfig::Robotiq {
            robot.connect_robotiq()?;
        }
        robot.power_up()?;
        robot.open_link()?;
        robot.start_program()?;
        Ok(robot)
    }

    /// The target-point source for observations (none: observations carry no points).
    pub fn with_target_points(mut self, source: Box<dyn TargetPointSource>) -> Self {
        self.points = Some(source);
        self
    }

    /// Whether the task is achieved, as the point source judges it (`sadp-ursim --scene`: the
    /// simulator's predicate); `None` where nothing can judge (a real arm with a camera).
    pub fn task_success(&mut self) -> Result<Option<bool>, RobotError> {
        match self.points.as_mut().and_then(|p| p.judge()) {
            Some(judge) => judge.task_success(),
            None => Ok(None),
        }
    }

    /// How this driver was configured (its workspace and step limits, ports, gripper).
    pub fn config(&self) -> &Ur5eConfig {
        &self.config
    }

    /// The controller's `PolyscopeVersion` reply.
    pub fn polyscope_version(&self) -> &str {
        &self.polyscope
    }

    /// The latest controller state.
    pub fn arm_state(&self) -> Option<ArmState> {
        link::lock(&self.link).arm
    }

    /// Round trips from a new command to the program's acknowledgement, in seconds.
    pub fn round_trips(&self) -> Vec<f64> {
        link::lock(&self.link).round_trips.clone()
    }

    /// RTDE output packages received so far on the current link (each answered by one input).
    pub fn packages(&self) -> u64 {
        link::lock(&self.link).packages
    }

    /// Servo tracking error so far: (mean, max) distance in metres from the actual TCP to the
    /// target sent the cycle before, over the cycles spent servoing.
    pub fn tracking_error(&self) -> (f64, f64) {
        let g = link::lock(&self.link);
        let mean = if g.tracking_n > 0 {
            g.tracking_sum / g.tracking_n as f64
        } else {
            0.0
        };
        (mean, g.tracking_max)
    }

    /// The servo target last sent to the controller (`[x, y, z, rx, ry, rz]`).
    pub fn last_sent_target(&self) -> Option<[f64; 6]> {
        link::lock(&self.link).sent
    }

    /// Why the robot cannot move now, as one line; `None` when ready.
    pub fn fault(&self) -> Option<String> {
        if self.stop.is_stopped() {
            return Some(STOPPED.into());
        }
        let g = link::lock(&self.link);
        if let Some(f) = &g.fault {
            return Some(f.clone());
        }
        match &g.arm {
            None => Some("no RTDE data yet".into()),
            Some(a) => gate(a),
        }
    }

    fn power_up(&mut self) -> Result<(), RobotError> {
        let mode = self.dashboard.robot_mode().map_err(dash_err)?;
        if mode == "RUNNING" {
            return Ok(());
        }
        if !self.config.power_on {
            return Err(RobotError::NotReady(format!(
                "the arm is not powered on with brakes released (robot mode {mode}): do it on \
                 the pendant, or set SADP_UR_POWER_ON=1 to let the workstation power it on"
            )));
        }
        let safety = self.dashboard.safety_status().map_err(dash_err)?;
        if safety.contains("EMERGENCY") {
            return Err(RobotError::NotReady(
                "emergency stop engaged: release the e-stop button, then recover".into(),
            ));
        }
        self.dashboard.power_on().map_err(dash_err)?;
        self.poll_mode(&["IDLE", "RUNNING"])?;
        self.dashboard.brake_release().map_err(dash_err)?;
        self.poll_mode(&["RUNNING"])
    }

    /// Polls `robotmode` (each poll is a round trip to the controller) until one of `want`.
    fn poll_mode(&mut self, want: &[&str]) -> Result<(), RobotError> {
        let deadline = Instant::now() + Duration::from_secs(10);
        loop {
            let m = self.dashboard.robot_mode().map_err(dash_err)?;
            if want.contains(&m.as_str()) {
                return Ok(());
            }
            if Instant::now() > deadline {
                return Err(RobotError::NotReady(format!(
                    "robot mode stayed {m}, expected {want:?}"
                )));
            }
        }
    }

    fn open_link(&mut self) -> Result<(), RobotError> {
        self.close_link();
        let addr = SocketAddr::new(self.config.host, self.config.ports.rtde);
        let deadline = Instant::now() + self.config.connect_timeout;
        // A controller may still hold the old connection's inputs for a moment: retry IN_USE.
        let (client, recipe) = loop {
            let mut client =
                RtdeClient::connect(addr, self.config.connect_timeout).map_err(rtde_err)?;
            match link::setup(
                &mut client,
                self.config.frequency,
                self.rtde_gripper().as_ref(),
            ) {
                Ok(r) => break (client, r),
                Err(RtdeError::InUse { .. }) if Instant::now() < deadline => {
                    client.close();
                }
                Err(e) => return Err(rtde_err(e)),
            }
        };
        self.link = Arc::new(Link::new(self.stop.flag()));
        let cfg = LinkConfig {
            frequency: self.config.frequency,
            max_tcp_speed: self.config.max_tcp_speed,
            max_rot_speed: self.config.max_rot_speed,
            late_after: self.config.late_after,
        };
        self.thread = Some(link::spawn(
            client,
            recipe,
            self.rtde_gripper(),
            self.link.clone(),
            cfg,
        ));
        if !self
            .link
            .wait_until(self.config.connect_timeout, |s| s.arm.is_some())
        {
            return Err(RobotError::Connection {
                endpoint: addr.to_string(),
                reason: "no RTDE data package after START".into(),
            });
        }
        Ok(())
    }

    /// What the link writes to RTDE for the gripper: the digital output, or nothing when the
    /// Robotiq URCap drives it.
    fn rtde_gripper(&self) -> Box<dyn GripperAdapter> {
        match self.config.gripper {
            GripperConfig::DigitalOutput { .. } => Box::new(self.gripper),
            GripperConfig::Robotiq => Box::new(NoRtdeGripper),
        }
    }

    fn close_link(&mut self) {
        self.link.stop.store(true, Ordering::SeqCst);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }

    /// Uploads the servo program, waits until it runs, and primes the target to the TCP.
    fn start_program(&mut self) -> Result<(), RobotError> {
        // The controller's state after a power-up or unlock arrives within a few packages.
        self.link.wait_until(Duration::from_secs(1), |s| {
            s.arm
                .is_some_and(|a| a.robot_mode == 7 && a.safety_mode == 1)
        });
        let arm = self.wait_arm()?;
        if let Some(why) = gate(&arm).filter(|_| arm.robot_mode != 7 || arm.safety_mode != 1) {
            return Err(RobotError::NotReady(format!(
                "cannot start the servo program: {why}"
            )));
        }
        let gripper = match &self.robotiq {
            Some(g) => g.requested_command(),
            None => self
                .gripper
                .opening(arm.digital_outputs, arm.digital_inputs),
        };
        self.seq = arm.ack.wrapping_add(1);
        {
            let mut g = link::lock(&self.link);
            g.command = Some(Command {
                mode: script::MODE_HOLD,
                seq: self.seq,
                goal: arm.tcp,
                lookahead: self.config.lookahead,
                gain: self.config.gain,
                speed: self.config.move_speed,
                accel: self.config.move_accel,
                gripper,
            });
            g.sent = None;
        }
        let addr = SocketAddr::new(self.config.host, self.config.ports.script);
        script::upload_program(addr, &script::program_text(), self.config.connect_timeout)
            .map_err(|e| RobotError::Connection {
                endpoint: addr.to_string(),
                reason: format!("program upload failed: {e}"),
            })?;
        let seq = self.seq;
        let ok = self.link.wait_until(Duration::from_secs(5), |s| {
            s.fault.is_some()
                || s.arm.is_some_and(|a| {
                    a.runtime_state == 2 && a.robot_status_bits & 2 != 0 && a.ack == seq
                })
        });
        if let Some(f) = link::lock(&self.link).fault.clone() {
            return Err(RobotError::Fault(f));
        }
        if !ok {
            return Err(RobotError::NotReady(
                "servo program did not start within 5 s (runtime_state not PLAYING)".into(),
            ));
        }
        // Prime: servo to where the arm is, and return once that target has gone out (the link
        // starts the servo interpolation at the actual TCP).
        let arm = self.wait_arm()?;
        self.set_command(script::MODE_SERVO_POSE, arm.tcp, None);
        self.link.wait_until(self.config.connect_timeout, |s| {
            s.sent.is_some() || s.fault.is_some()
        });
        Ok(())
    }

    fn wait_arm(&self) -> Result<ArmState, RobotError> {
        self.link
            .wait_until(self.config.connect_timeout, |s| s.arm.is_some());
        link::lock(&self.link)
            .arm
            .ok_or_else(|| RobotError::NotReady("no RTDE data from the controller".into()))
    }

    fn set_command(&mut self, mode: i32, goal: [f64; 6], gripper: Option<f64>) {
        let mut g = link::lock(&self.link);
        if let Some(c) = g.command.as_mut() {
            if mode != c.mode || mode == script::MODE_MOVE_L || mode == script::MODE_MOVE_J {
                self.seq = self.seq.wrapping_add(1);
            }
            c.mode = mode;
            c.seq = self.seq;
            c.goal = goal;
            if let Some(gr) = gripper {
                c.gripper = gr;
            }
        }
        if mode != script::MODE_SERVO_POSE {
            g.sent = None;
        }
    }

    fn check_ready(&self) -> Result<ArmState, RobotError> {
        self.check_stop()?;
        if let Some(f) = self.fault() {
            return Err(RobotError::NotReady(f));
        }
        let arm = self.wait_arm()?;
        self.check_fresh()?;
        Ok(arm)
    }

    /// `Err` when the controller state is too old to act on ([`link::stale`]).
    fn check_fresh(&self) -> Result<(), RobotError> {
        let at = link::lock(&self.link).received_at;
        match link::stale(at, Instant::now(), self.config.late_after) {
            Some(why) => Err(RobotError::Fault(why)),
            None => Ok(()),
        }
    }

    /// `Err(Stopped)` while the operator's stop is in force.
    fn check_stop(&self) -> Result<(), RobotError> {
        if self.stop.is_stopped() {
            return Err(RobotError::Stopped(STOPPED.into()));
        }
        Ok(())
    }

    /// Moves to joint positions by moveJ and waits for arrival; a stop interrupts the move (the
    /// program decelerates the arm to rest) and returns `Err(Stopped)` at once. Only `reset`
    /// (the operator's `x`, a new episode) moves this way.
    pub fn move_joints(&mut self, q: [f64; 6]) -> Result<(), RobotError> {
        self.check_ready()?;
        if q.iter()
            .any(|v| !v.is_finite() || v.abs() > sadp_robot::kinematics::JOINT_LIMIT)
        {
            return Err(RobotError::InvalidAction(format!(
                "joint target {q:?} is not finite or beyond ±2π"
            )));
        }
        self.set_command(script::MODE_MOVE_J, q, None);
        self.wait_move()
    }

    fn wait_move(&mut self) -> Result<(), RobotError> {
        let seq = self.seq;
        let ok = self.link.wait_until(Duration::from_secs(30), |s| {
            s.fault.is_some()
                || s.arm.is_some_and(|a| {
                    gate(&a).is_some()
                        || (a.ack == seq && a.program_status == script::STATUS_ARRIVED)
                })
        });
        self.check_stop()?;
        if let Some(f) = self.fault() {
            return Err(RobotError::Fault(f));
        }
        if !ok {
            return Err(RobotError::Fault("move did not finish within 30 s".into()));
        }
        let arm = self.wait_arm()?;
        self.set_command(script::MODE_SERVO_POSE, arm.tcp, None);
        Ok(())
    }

    /// The operator's recovery ([`Robot::recover`]): reconnects a dropped link, unlocks a
    /// protective stop only when `recovery` says the operator confirmed it (once the controller
    /// allows it), powers up after a released e-stop only with `power_on`, lifts the operator's
    /// stop, re-uploads the program and re-primes the servo target to the actual pose. Nothing
    /// moves. Refuses (one line) while an e-stop is still engaged.
    fn recover_now(&mut self, recovery: Recovery) -> Result<(), RobotError> {
        let dash_addr = SocketAddr::new(self.config.host, self.config.ports.dashboard);
        if self.dashboard.safety_status().is_err() {
            self.dashboard = DashboardClient::connect(dash_addr, self.config.connect_timeout)
                .map_err(dash_err)?;
        }
        let safety = self.dashboard.safety_status().map_err(dash_err)?;
        if safety.contains("EMERGENCY") {
            return Err(RobotError::NotReady(
                "emergency stop engaged: release the e-stop button, then recover".into(),
            ));
        }
        if safety.contains("PROTECTIVE") && !recovery.unlock_protective_stop {
            return Err(RobotError::NotReady(
                "protective stop: inspect its cause, then confirm the unlock (recover with \
                 unlock_protective_stop)"
                    .into(),
            ));
        }
        if safety.contains("PROTECTIVE") {
            let deadline = Instant::now() + self.config.unlock_timeout;
            loop {
                let reply = self
                    .dashboard
                    .command("unlock protective stop")
                    .map_err(dash_err)?;
                if reply.starts_with("Protective stop releasing") {
                    break;
                }
                if Instant::now() > deadline {
                    return Err(RobotError::NotReady(format!(
                        "protective stop not unlocked: {reply}"
                    )));
                }
                // The controller refuses for a few seconds: wait one RTDE package, ask again.
                let n = link::lock(&self.link).packages;
                self.link
                    .wait_until(Duration::from_millis(50), |s| s.packages > n);
            }
        }
        // The URCap's socket goes down with the controller's (a dropped link, a restart): a
        // gripper that no longer answers is connected (and activated) again,
        // before the stop is cleared: a gripper that cannot be reached leaves it in force.
        if self.config.gripper == GripperConfig::Robotiq
            && self.robotiq.as_mut().is_none_or(|g| g.get("STA").is_err())
        {
            self.connect_robotiq()?;
        }
        self.power_up()?;
        self.stop.clear();
        let link_dead =
            self.link.stop.load(Ordering::SeqCst) || link::lock(&self.link).fault.is_some();
        if link_dead {
            self.open_link()?;
        }
        self.start_program()
    }

    /// Connects to (and activates) the Robotiq gripper through the URCap's server.
    fn connect_robotiq(&mut self) -> Result<(), RobotError> {
        let addr = SocketAddr::new(self.config.host, self.config.ports.gripper);
        self.robotiq = Some(RobotiqGripper::connect(addr, self.config.connect_timeout)?);
        Ok(())
    }

    fn observe_now(&mut self) -> Result<Observation, RobotError> {
        let arm = self.wait_arm()?;
        if let Some(f) = link::lock(&self.link).fault.clone()
            && f.starts_with("connection")
        {
            return Err(RobotError::Connection {
                endpoint: format!("{}:{}", self.config.host, self.config.ports.rtde),
                reason: f,
            });
        }
        self.check_fresh()?;
        let gripper = match self.robotiq.as_mut() {
            Some(g) => g.opening()?,
            None => self
                .gripper
                .opening(arm.digital_outputs, arm.digital_inputs),
        };
        let proprio = self.proprio.build(arm.q, wire_to_pose(&arm.tcp), gripper);
        let target_points = match self.points.as_mut() {
            Some(p) => p.target_points(&self.objects)?,
            None => Vec::new(),
        };
        let obs = Observation {
            t: arm.timestamp,
            proprio,
            target_points,
            rgb: None,
            depth: None,
        };
        obs.validate()
            .map_err(|e| RobotError::Fault(format!("controller state invalid: {e}")))?;
        Ok(obs)
    }
}

impl Robot for Ur5eRobot {
    fn kind(&self) -> &str {
        "ur5e"
    }

    /// Re-arranges the scene where the point source owns it (the emulator's simulator: it names
    /// the start joints), then moves to those joints, or to `home_q`, by moveJ.
    fn reset(&mut self, scene: SceneSpec) -> Result<Observation, RobotError> {
        let start = match self.points.as_mut() {
            Some(p) => p.reset_scene(scene)?,
            None => None,
        };
        if start.is_some() {
            // The source re-arranged its world for `scene`: its objects are the scene's (the
            // last task's names would be unknown there), as the simulator's reset does.
            self.objects = scene
                .task
                .scene_objects()
                .iter()
                .map(|s| (*s).to_owned())
                .collect();
        }
        // An episode starts with the fingers open, as the simulator's reset does.
        match self.robotiq.as_mut() {
            Some(g) => g.command(1.0)?,
            None => {
                if let Some(c) = link::lock(&self.link).command.as_mut() {
                    c.gripper = 1.0;
                }
            }
        }
        if let Some(q) = start.or(self.config.home_q) {
            self.move_joints(q)?;
        }
        self.proprio.rest();
        self.observe_now()
    }

    fn set_target_objects(&mut self, names: &[String]) -> Result<(), RobotError> {
        self.objects = names.to_vec();
        Ok(())
    }

    fn points_source(&self) -> &str {
        self.points.as_ref().map_or("none", |p| p.points_source())
    }

    fn observe(&mut self) -> Result<Observation, RobotError> {
        self.observe_now()
    }

    fn gripper_feedback(&self) -> GripperFeedback {
        self.config.gripper.feedback()
    }

    fn apply(&mut self, action: &Action) -> Result<ApplyReport, RobotError> {
        let arm = self.check_ready()?;
        let step_end = arm.timestamp + self.config.min_step.as_secs_f64();
        let mut report = ApplyReport::default();
        let pose = Pose::new(action.tcp.position, action.tcp.orientation)
            .map_err(|e| RobotError::InvalidAction(e.to_string()))?;
        if !action.gripper.is_finite() {
            return Err(RobotError::InvalidAction(format!(
                "gripper command {} is not finite",
                action.gripper
            )));
        }
        let mut position = pose.position;
        report.clamped = self.config.workspace.clamp(&mut position);
        let away = distance(&pose_to_wire(&Pose { position, ..pose }), &arm.tcp);
        if away > self.config.max_step && away.is_finite() {
            // Supervised motion only: a step no longer than the limit, towards the target.
            let s = self.config.max_step / away;
            position = std::array::from_fn(|i| arm.tcp[i] + (position[i] - arm.tcp[i]) * s);
            report.clamped.push(format!(
                "target {away:.3} m away: step clamped to {} m",
                self.config.max_step
            ));
        }
        let goal = pose_to_wire(&Pose { position, ..pose });
        let gripper = action.gripper.clamp(0.0, 1.0);
        let grip_changed = link::lock(&self.link)
            .command
            .is_some_and(|c| (c.gripper >= 0.5) != (gripper >= 0.5));
        self.proprio.begin_step(arm.q);
        if let Some(g) = self.robotiq.as_mut() {
            // Observed as it moves: no settle wait (the step's own period covers it).
            g.command(gripper)?;
        } else if grip_changed {
            self.set_command(script::MODE_SERVO_POSE, arm.tcp, Some(gripper));
            let until = arm.timestamp + self.config.gripper_settle.as_secs_f64();
            let wait = self.config.gripper_settle + self.config.connect_timeout;
            self.link.wait_until(wait, |s| {
                s.fault.is_some() || s.arm.is_some_and(|a| a.timestamp >= until)
            });
            self.check_stop()?;
            if let Some(f) = self.fault() {
                return Err(RobotError::Fault(f));
            }
        }
        self.set_command(script::MODE_SERVO_POSE, goal, Some(gripper));
        let tol = self.config.settle_tolerance;
        let settled = self.link.wait_until(self.config.apply_timeout, |s| {
            s.fault.is_some()
                || s.arm.is_some_and(|a| {
                    gate(&a).is_some()
                        || a.program_status == script::STATUS_NO_IK
                        || (s.sent == Some(goal)
                            && a.timestamp >= step_end
                            && (distance(&a.tcp, &goal) <= tol
                                || (distance(&a.tcp, &goal) <= NEAR_TARGET
                                    && a.qd.iter().all(|v| v.abs() < AT_REST_QD))))
                })
        });
        self.check_stop()?;
        if let Some(f) = self.fault() {
            return Err(RobotError::Fault(f));
        }
        if self
            .arm_state()
            .is_some_and(|a| a.program_status == script::STATUS_NO_IK)
        {
            let sent = self.last_sent_target().unwrap_or(goal);
            return Err(RobotError::Unreachable(format!(
                "no inverse-kinematics solution for the servo target {:?} (goal {:?})",
                &sent[..3],
                &goal[..3]
            )));
        }
        if !settled {
            report.clamped.push(format!(
                "target not reached within {:.1} s (tolerance {} m)",
                self.config.apply_timeout.as_secs_f64(),
                tol
            ));
        }
        Ok(report)
    }

    /// Stops through the stop handle (flag + the handle's own dashboard `stop`); `Err` when the
    /// controller did not confirm.
    fn stop(&mut self) -> Result<(), RobotError> {
        self.proprio.rest();
        if let Some(arm) = self.arm_state() {
            self.set_command(script::MODE_STOP, arm.tcp, None);
        }
        self.stop.stop()
    }

    fn status(&self) -> RobotStatus {
        match self.fault() {
            None => RobotStatus::Ready,
            Some(reason) if self.stop.is_stopped() => RobotStatus::Stopped { reason },
            Some(reason) => RobotStatus::Fault { reason },
        }
    }

    fn stop_handle(&self) -> Option<Arc<dyn StopHandle>> {
        Some(self.stop.clone())
    }

    fn recover(&mut self, recovery: Recovery) -> Result<(), RobotError> {
        self.recover_now(recovery)
    }

    /// The judge of the target-point source, when it has one (`sadp-ursim --scene`'s world).
    fn success_judge(&mut self) -> Option<&mut dyn SuccessJudge> {
        self.points.as_mut()?.judge()
    }
}

impl Drop for Ur5eRobot {
    fn drop(&mut self) {
        self.close_link();
    }
}
