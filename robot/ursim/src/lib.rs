//! `sadp-ursim`: a UR5e controller emulator that speaks the controller's interfaces on a
//! configurable address (loopback by default): RTDE (30004), dashboard (29999), the primary /
//! secondary / real-time script ports (30001–30003), plus a fault-injection control channel
//! (30005). Joint motion is integrated at 500 Hz of emulated time from servo targets and moves,
//! with the UR5e's kinematics and speed limits; the timestamp starts above 40 s.
//!
//! Port layout for a port base `B` (29999 gives the real ports): dashboard `B`, primary `B+2`,
//! secondary `B+3`, real-time `B+4`, RTDE `B+5`, control `B+6`, the Robotiq URCap's gripper
//! server `B+7` (63352 for B = 29999, as on a controller). Without a base every port is
//! picked free by the OS (tests run in parallel).

mod client;
mod dashboard_server;
mod faults;
mod motion;
mod programs;
mod robotiq;
mod rtde_server;
mod scene;
mod scene_wire;
mod script_server;
mod state;

use std::net::{IpAddr, Ipv4Addr, SocketAddr, TcpListener};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

pub use client::RemoteScenePoints;
pub use faults::{Fault, Malformation};
pub use scene::{EmulatedScene, RobotScene, SCENE_PERIOD, UrSimPoints};
pub use scene_wire::{
    Aabb, parse_aabb_reply, parse_complete_reply, parse_drop_reply, parse_fraction_reply,
    parse_points_reply, parse_scene, parse_start_reply, parse_success_reply,
};

use programs::Program;
use state::{CYCLE, Controller};

/// How to start the emulator.
#[derive(Debug, Clone, PartialEq)]
pub struct UrSimConfig {
    /// Address to bind (loopback by default).
    pub bind: IpAddr,
    /// Port base (see the module docs); `None` picks free ports.
    pub port_base: Option<u16>,
    /// Joint positions at power-up.
    pub initial_q: [f64; 6],
    /// Seconds after a protective stop during which `unlock protective stop` is refused.
    pub unlock_delay_s: f64,
    /// Controller version reported over RTDE and the dashboard.
    pub version: [u32; 4],
    /// Power on and release the brakes at start (a real arm boots powered off).
    pub powered: bool,
    /// The TCP relative to the flange, as set on the pendant (the simulator's gripper uses
    /// 0.15 m along the flange z axis); zero reports the flange.
    pub tcp_offset: [f64; 3],
    /// Emulated cycles per 2 ms of wall time: 1 is real time (the RTDE timing contract), 5 runs
    /// the controller five times faster than the clock on the wall. Everything the controller
    /// times (RTDE output frequency, the input watchdog, the unlock delay, moves, the scene) is
    /// in emulated time and speeds up with it; the `late <ms>` fault holds packages for `ms` of
    /// wall time (what a client's lateness check measures). While a client lags its program's
    /// RTDE watchdog by a fifth of its window, the clock runs in real time until it answers (a
    /// shared, busy host slows the emulation instead of tripping the watchdog). In
    /// `1..=`[`MAX_SPEED`].
    pub speed: f64,
}

/// The fastest [`UrSimConfig::speed`] accepted: on a 2-core host with one client connected the
/// clock and the RTDE stream keep up to about this (docs/PERFORMANCE.md).
pub const MAX_SPEED: f64 = 20.0;

impl Default for UrSimConfig {
    fn default() -> Self {
        Self {
            bind: IpAddr::V4(Ipv4Addr::LOCALHOST),
            port_base: None,
            initial_q: sadp_robot::kinematics::HOME_Q,
            unlock_delay_s: 5.0,
            version: [5, 21, 0, 0],
            powered: false,
            tcp_offset: [0.0; 3],
            speed: 1.0,
        }
    }
}

/// The ports the emulator listens on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct UrSimPorts {
    pub dashboard: u16,
    pub primary: u16,
    pub secondary: u16,
    pub realtime: u16,
    pub rtde: u16,
    pub control: u16,
    /// The Robotiq URCap's gripper server (63352 with the real layout, else base + 7).
    pub gripper: u16,
}

/// What the emulator is doing, for tests and the status line.
#[derive(Debug, Clone, PartialEq)]
pub struct UrSimSnapshot {
    pub time: f64,
    pub q: [f64; 6],
    pub qd: [f64; 6],
    /// TCP pose `[x, y, z, rx, ry, rz]`.
    pub tcp: [f64; 6],
    pub robot_mode: i32,
    pub safety_mode: i32,
    pub program_running: bool,
    pub program: Option<String>,
    pub last_stop_reason: Option<String>,
    pub digital_out: u8,
    pub rtde_clients: usize,
}

/// Why the emulator could not start.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum UrSimError {
    #[error("cannot bind {addr}: {reason}")]
    Bind { addr: SocketAddr, reason: String },
    #[error("port base {0} leaves no room for the ports above it (B … B+7)")]
    PortBase(u16),
    #[error("speed {0} is not a number from 1 to {MAX_SPEED} (emulated cycles per wall cycle)")]
    Speed(f64),
}

/// The running program and its name.
#[derive(Debug)]
pub(crate) struct Loaded {
    pub(crate) program: Program,
    pub(crate) name: String,
}

/// What every server thread shares.
#[derive(Debug)]
pub(crate) struct Shared {
    pub(crate) ctl: Mutex<Controller>,
    pub(crate) program: Mutex<Option<Loaded>>,
    /// The last program text, for `play`.
    pub(crate) last_text: Mutex<Option<String>>,
    pub(crate) tick: Condvar,
    pub(crate) tick_count: Mutex<u64>,
    pub(crate) shutdown: AtomicBool,
    /// Packages are held back until this many µs after `epoch`.
    pub(crate) late_until_us: AtomicU64,
    pub(crate) epoch: Instant,
    pub(crate) connections: Mutex<Vec<(u64, std::net::TcpStream)>>,
    pub(crate) next_conn: AtomicU64,
    /// Input variable → the RTDE connection that owns it.
    pub(crate) input_owner: Mutex<std::collections::HashMap<String, u64>>,
    pub(crate) malformed: Mutex<Vec<(u64, Malformation)>>,
    pub(crate) rtde_clients: AtomicU64,
    /// The dashboard answers nothing ([`Fault::DashboardDown`]).
    pub(crate) dashboard_down: AtomicBool,
    pub(crate) version: [u32; 4],
    /// The world the arm acts in, if one is embedded (see [`EmulatedScene`]).
    pub(crate) scene: Mutex<scene::SceneSlot>,
}

pub(crate) fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

impl Shared {
    /// Loads and starts a program (if the arm can move), replacing the running one.
    pub(crate) fn load_program(&self, text: &str) -> Result<String, String> {
        let Some((mut program, name)) = Program::detect(text) else {
            return Err("no program (secondary programs are ignored)".into());
        };
        *lock(&self.last_text) = Some(text.to_owned());
        let mut ctl = lock(&self.ctl);
        if !ctl.can_move() {
            return Err(format!(
                "program {name} not started: robot_mode {} safety_mode {}",
                ctl.robot_mode, ctl.safety_mode
            ));
        }
        ctl.stop_program("replaced by a new program");
        ctl.last_stop_reason = None;
        ctl.program_running = true;
        program.on_start(&mut ctl);
        *lock(&self.program) = Some(Loaded {
            program,
            name: name.clone(),
        });
        Ok(name)
    }

    /// Registers a connection so that a drop fault can close it.
    pub(crate) fn register(&self, s: &std::net::TcpStream) -> u64 {
        let id = self.next_conn.fetch_add(1, Ordering::SeqCst);
        if let Ok(c) = s.try_clone() {
            lock(&self.connections).push((id, c));
        }
        id
    }

    pub(crate) fn unregister(&self, id: u64) {
        lock(&self.connections).retain(|(i, _)| *i != id);
        lock(&self.input_owner).retain(|_, owner| *owner != id);
    }

    fn tick(&self) {
        let mut ctl = lock(&self.ctl);
        let mut program = lock(&self.program);
        ctl.time += CYCLE;
        if !ctl.can_move() && !matches!(ctl.motion, motion::Motion::Hold) {
            if !matches!(ctl.motion, motion::Motion::Stop { .. }) {
                ctl.motion = motion::Motion::Stop { decel: 20.0 };
            }
            if ctl.program_running {
                ctl.stop_program("robot not running");
            }
        }
        if let Some(w) = ctl.watchdog.clone() {
            let last = ctl.input_seen.get(&w.variable).copied().unwrap_or(ctl.time);
            if w.min_frequency > 0.0 && ctl.time - last > 1.0 / w.min_frequency {
                let msg = format!(
                    "RTDE input watchdog: no {} for {:.0} ms (minimum {} Hz)",
                    w.variable,
                    (ctl.time - last) * 1e3,
                    w.min_frequency
                );
                ctl.stop_program(&msg);
            }
        }
        let c = &mut *ctl;
        let event = c
            .motion
            .step(&c.kin, &mut c.q, &mut c.qd, &mut c.target_q, CYCLE);
        // The gripper follows digital output 0 (high = close) at 10 cm/s over an 8.5 cm stroke.
        let closing = c.digital_out & 1 == 1;
        let rate = CYCLE / 0.85;
        c.gripper_opening = if closing {
            (c.gripper_opening - rate).max(0.0)
        } else {
            (c.gripper_opening + rate).min(1.0)
        };
        if c.program_running
            && let Some(loaded) = program.as_mut()
        {
            loaded.program.step(c, event);
        }
        c.robotiq.step(c.time, CYCLE);
        // A Robotiq gripper, once active, drives the scene's fingers; else digital output 0.
        let command = c.robotiq.command(c.time).unwrap_or(c.gripper_opening);
        let (q, opening, time) = (c.q, command, c.time);
        drop(program);
        drop(ctl);
        scene::step(self, &q, opening, time);
        *lock(&self.tick_count) += 1;
        self.tick.notify_all();
    }
}

/// A running emulator; dropping it (or `shutdown`) stops every thread.
#[derive(Debug)]
pub struct UrSim {
    shared: Arc<Shared>,
    ports: UrSimPorts,
    bind: IpAddr,
    threads: Vec<JoinHandle<()>>,
}

fn bind(addr: IpAddr, port: u16) -> Result<TcpListener, UrSimError> {
    let sa = SocketAddr::new(addr, port);
    let l = TcpListener::bind(sa).map_err(|e| UrSimError::Bind {
        addr: sa,
        reason: e.to_string(),
    })?;
    l.set_nonblocking(true).map_err(|e| UrSimError::Bind {
        addr: sa,
        reason: e.to_string(),
    })?;
    Ok(l)
}

fn port_of(l: &TcpListener) -> u16 {
    l.local_addr().map(|a| a.port()).unwrap_or(0)
}

impl UrSim {
    /// Binds every port and starts the controller clock and the servers.
    pub fn start(config: UrSimConfig) -> Result<UrSim, UrSimError> {
        if !(config.speed.is_finite() && (1.0..=MAX_SPEED).contains(&config.speed)) {
            return Err(UrSimError::Speed(config.speed));
        }
        let offsets = [0u16, 2, 3, 4, 5, 6, 7];
        let ports: Vec<u16> = match config.port_base {
            Some(b) => {
                if b > u16::MAX - 7 || b == 0 {
                    return Err(UrSimError::PortBase(b));
                }
                let mut ports: Vec<u16> = offsets.iter().map(|o| b + o).collect();
                if b == 29999 {
                    ports[6] = 63352;
                }
                ports
            }
            None => vec![0; 7],
        };
        let listeners: Vec<TcpListener> = ports
            .iter()
            .map(|p| bind(config.bind, *p))
            .collect::<Result<_, _>>()?;
        let p = UrSimPorts {
            dashboard: port_of(&listeners[0]),
            primary: port_of(&listeners[1]),
            secondary: port_of(&listeners[2]),
            realtime: port_of(&listeners[3]),
            rtde: port_of(&listeners[4]),
            control: port_of(&listeners[5]),
            gripper: port_of(&listeners[6]),
        };
        let mut ctl = Controller::new(config.initial_q, config.unlock_delay_s);
        ctl.kin = sadp_robot::kinematics::Ur5eKinematics::new().with_tool(
            sadp_robot::kinematics::Transform::from_translation(config.tcp_offset),
        );
        if config.powered {
            ctl.robot_mode = state::robot_mode::RUNNING;
        }
        let shared = Arc::new(Shared {
            ctl: Mutex::new(ctl),
            program: Mutex::new(None),
            last_text: Mutex::new(None),
            tick: Condvar::new(),
            tick_count: Mutex::new(0),
            shutdown: AtomicBool::new(false),
            late_until_us: AtomicU64::new(0),
            epoch: Instant::now(),
            connections: Mutex::new(Vec::new()),
            next_conn: AtomicU64::new(1),
            input_owner: Mutex::new(Default::default()),
            malformed: Mutex::new(Vec::new()),
            rtde_clients: AtomicU64::new(0),
            dashboard_down: AtomicBool::new(false),
            version: config.version,
            scene: Mutex::new(scene::SceneSlot::default()),
        });
        let mut threads = Vec::new();
        let mut it = listeners.into_iter();
        let mut next = || it.next().ok_or(UrSimError::PortBase(0));
        let (dash, prim, sec, rt, rtde, control, gripper) = (
            next()?,
            next()?,
            next()?,
            next()?,
            next()?,
            next()?,
            next()?,
        );
        threads.push(spawn_clock(shared.clone(), config.speed));
        threads.push(dashboard_server::spawn(dash, shared.clone()));
        for l in [prim, sec, rt] {
            threads.push(script_server::spawn(l, shared.clone()));
        }
        threads.push(rtde_server::spawn(rtde, shared.clone()));
        threads.push(dashboard_server::spawn_control(control, shared.clone()));
        threads.push(robotiq::spawn(gripper, shared.clone()));
        Ok(UrSim {
            shared,
            ports: p,
            bind: config.bind,
            threads,
        })
    }

    /// The ports in use.
    pub fn ports(&self) -> UrSimPorts {
        self.ports
    }

    /// `bind:port` for a port.
    pub fn addr(&self, port: u16) -> SocketAddr {
        SocketAddr::new(self.bind, port)
    }

    /// Injects a fault.
    pub fn inject(&self, fault: Fault) {
        inject(&self.shared, fault);
    }

    /// Embeds a world for the arm to act in: it is stepped with the arm every 10 ms of emulated
    /// time and serves target points through [`UrSim::point_source`].
    pub fn set_scene(&self, scene: Box<dyn EmulatedScene>) {
        lock(&self.shared.scene).scene = Some(scene);
    }

    /// Re-arranges the embedded scene for `scene` (as the control channel's `reset TASK SEED`
    /// does) and returns the joints the arm must start from (`None`: a fixed world); the scene
    /// stays frozen until the arm gets there.
    pub fn reset_scene(
        &self,
        scene: sadp_robot::SceneSpec,
    ) -> Result<Option<[f64; 6]>, sadp_robot::RobotError> {
        scene::reset(&self.shared, scene)
    }

    /// Whether the embedded scene's task is achieved (`None`: no judge).
    pub fn task_success(&self) -> Result<Option<bool>, sadp_robot::RobotError> {
        scene::task_success(&self.shared)
    }

    /// A [`sadp_robot::TargetPointSource`] reading the embedded scene (for `Ur5eRobot`).
    pub fn point_source(&self) -> UrSimPoints {
        UrSimPoints::new(self.shared.clone())
    }

    /// The controller's state now.
    pub fn snapshot(&self) -> UrSimSnapshot {
        snapshot(&self.shared)
    }

    /// Stops every thread and closes every socket.
    pub fn shutdown(mut self) {
        self.stop();
    }

    fn stop(&mut self) {
        self.shared.shutdown.store(true, Ordering::SeqCst);
        close_all(&self.shared);
        self.shared.tick.notify_all();
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
    }

    /// Blocks until the process is asked to stop (for the binary).
    pub fn wait(&self) {
        while !self.shared.shutdown.load(Ordering::SeqCst) {
            let guard = lock(&self.shared.tick_count);
            let _ = self
                .shared
                .tick
                .wait_timeout(guard, Duration::from_millis(200));
        }
    }
}

impl Drop for UrSim {
    fn drop(&mut self) {
        self.stop();
    }
}

pub(crate) fn close_all(shared: &Shared) {
    for (_, c) in lock(&shared.connections).drain(..) {
        let _ = c.shutdown(std::net::Shutdown::Both);
    }
    lock(&shared.input_owner).clear();
}

pub(crate) fn inject(shared: &Shared, fault: Fault) {
    match fault {
        Fault::DropConnections => close_all(shared),
        Fault::DashboardDown => shared.dashboard_down.store(true, Ordering::SeqCst),
        Fault::DashboardUp => shared.dashboard_down.store(false, Ordering::SeqCst),
        Fault::LatePackets { ms } => {
            let until = shared.epoch.elapsed().as_micros() as u64 + ms * 1000;
            shared.late_until_us.store(until, Ordering::SeqCst);
        }
        Fault::Malformed(m) => {
            let ids: Vec<u64> = lock(&shared.connections).iter().map(|(i, _)| *i).collect();
            lock(&shared.malformed).extend(ids.into_iter().map(|i| (i, m)));
        }
        f => faults::apply(&mut lock(&shared.ctl), f),
    }
}

pub(crate) fn snapshot(shared: &Shared) -> UrSimSnapshot {
    let ctl = lock(&shared.ctl);
    let program = lock(&shared.program).as_ref().map(|l| l.name.clone());
    UrSimSnapshot {
        time: ctl.time,
        q: ctl.q,
        qd: ctl.qd,
        tcp: ctl.tcp_pose6(&ctl.q),
        robot_mode: ctl.robot_mode,
        safety_mode: ctl.safety_mode,
        program_running: ctl.program_running,
        program,
        last_stop_reason: ctl.last_stop_reason.clone(),
        digital_out: ctl.digital_out,
        rtde_clients: shared.rtde_clients.load(Ordering::SeqCst) as usize,
    }
}

/// The 500 Hz controller clock: `speed` cycles per 2 ms of wall time (a cycle's wall period is
/// `CYCLE / speed`); when the host falls behind it runs at most 10 cycles (20 ms of emulated
/// time, whatever the speed) to catch up and lets emulated time slip beyond that, so a stalled
/// host never makes the controller jump further than that between two packages. Faster than
/// real time, it runs in real time while a client is behind ([`client_behind`]).
fn spawn_clock(shared: Arc<Shared>, speed: f64) -> JoinHandle<()> {
    std::thread::spawn(move || {
        let period = Duration::from_secs_f64(CYCLE / speed);
        let real_time = Duration::from_secs_f64(CYCLE);
        let mut next = Instant::now() + period;
        while !shared.shutdown.load(Ordering::SeqCst) {
            let now = Instant::now();
            if now < next {
                std::thread::sleep(next - now);
            }
            if speed > 1.0 && client_behind(&shared) {
                shared.tick();
                next = Instant::now().max(next) + real_time;
                continue;
            }
            let mut n = 0;
            while Instant::now() >= next && n < 10 {
                shared.tick();
                next += period;
                n += 1;
            }
            if Instant::now() >= next {
                next = Instant::now() + period;
            }
        }
    })
}

/// Whether the running program's RTDE watchdog variable is older than a fifth of the
/// watchdog's window (20 ms of emulated time for the servo program's 10 Hz). At speed X a 10 Hz
/// watchdog gives a client 100/X ms of wall time to answer, which a client sharing a loaded
/// host with the emulator misses for no fault of its own (a real controller runs in real time
/// on its own hardware); so the clock runs in real time until the client has answered, and a
/// client that stays silent trips the watchdog 20/X + 80 ms of wall time after its last input
/// (100 ms in real time). A client that kicks the watchdog on a wall-clock timer rather than
/// per package is thereby slowed to about real time, never stopped.
fn client_behind(shared: &Shared) -> bool {
    let ctl = lock(&shared.ctl);
    ctl.watchdog
        .as_ref()
        .filter(|w| w.min_frequency > 0.0)
        .is_some_and(|w| {
            let seen = ctl.input_seen.get(&w.variable).copied();
            ctl.time - seen.unwrap_or(ctl.time) > 0.2 / w.min_frequency
        })
}

/// Connections served at once on each port; more are closed as soon as they are accepted (the
/// controller serves a handful; a client flooding a port cannot exhaust threads).
pub const MAX_CONNECTIONS: usize = 32;

/// Accept loop shared by the servers: polls a non-blocking listener until shutdown and runs
/// `handle` on a thread per connection, at most [`MAX_CONNECTIONS`] at a time.
pub(crate) fn accept_loop(
    listener: TcpListener,
    shared: Arc<Shared>,
    handle: fn(std::net::TcpStream, Arc<Shared>),
) -> JoinHandle<()> {
    std::thread::spawn(move || {
        let mut workers: Vec<JoinHandle<()>> = Vec::new();
        while !shared.shutdown.load(Ordering::SeqCst) {
            match listener.accept() {
                Ok((s, _)) => {
                    workers.retain(|w| !w.is_finished());
                    if workers.len() >= MAX_CONNECTIONS {
                        // Closed at once: the client reads end-of-stream, nothing else.
                        let _ = s.shutdown(std::net::Shutdown::Both);
                        continue;
                    }
                    let _ = s.set_nonblocking(false);
                    let _ = s.set_nodelay(true);
                    let sh = shared.clone();
                    workers.push(std::thread::spawn(move || handle(s, sh)));
                }
                Err(_) => std::thread::sleep(Duration::from_millis(5)),
            }
        }
        for w in workers {
            let _ = w.join();
        }
    })
}
