//! The RTDE link: a thread that owns the RTDE connection, reads every output package, and
//! answers each with the servo program's inputs (so the controller's watchdog sees the
//! workstation alive). It interpolates the servo target towards the goal under the client-side
//! speed limit, and records the first fault it sees as one line.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use super::fields::Value;
use super::gripper::GripperAdapter;
use super::rtde_client::{Recipe, RtdeClient, RtdeError, RtdeEvent};
use super::safety::{ArmState, step_towards};
use super::script;

/// The output variables the link reads, in recipe order.
pub(crate) const OUTPUTS: [&str; 13] = [
    "timestamp",
    "actual_q",
    "actual_qd",
    "actual_TCP_pose",
    "robot_mode",
    "safety_mode",
    "runtime_state",
    "robot_status_bits",
    "safety_status_bits",
    "actual_digital_output_bits",
    "actual_digital_input_bits",
    "output_int_register_24",
    "output_int_register_25",
];

/// The servo program's inputs.
pub(crate) const INPUTS: [&str; 12] = [
    "input_int_register_24",
    "input_int_register_25",
    "input_double_register_24",
    "input_double_register_25",
    "input_double_register_26",
    "input_double_register_27",
    "input_double_register_28",
    "input_double_register_29",
    "input_double_register_30",
    "input_double_register_31",
    "input_double_register_32",
    "input_double_register_33",
];

/// What the workstation asks of the program.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Command {
    pub(crate) mode: i32,
    pub(crate) seq: i32,
    /// Goal: pose `[x, y, z, rx, ry, rz]` (servo / moveL) or joints (moveJ).
    pub(crate) goal: [f64; 6],
    pub(crate) lookahead: f64,
    pub(crate) gain: f64,
    pub(crate) speed: f64,
    pub(crate) accel: f64,
    pub(crate) gripper: f64,
}

/// State shared between the link thread and the robot.
#[derive(Debug, Default)]
pub(crate) struct LinkState {
    pub(crate) arm: Option<ArmState>,
    /// When `arm` arrived (its age is checked before it is acted on).
    pub(crate) received_at: Option<Instant>,
    pub(crate) command: Option<Command>,
    /// The servo pose target actually sent (interpolated towards the goal); `None` outside
    /// `MODE_SERVO_POSE` (see [`next_target`]).
    pub(crate) sent: Option<[f64; 6]>,
    pub(crate) fault: Option<String>,
    pub(crate) last_text: Option<String>,
    pub(crate) packages: u64,
    /// Round trips measured from a new sequence number to its acknowledgement (s).
    pub(crate) round_trips: Vec<f64>,
    pending_seq: Option<(i32, Instant)>,
    /// Servo tracking: distance from the actual TCP to the target sent one cycle before (m),
    /// summed over `tracking_n` cycles while servoing, and its maximum.
    pub(crate) tracking_sum: f64,
    pub(crate) tracking_max: f64,
    pub(crate) tracking_n: u64,
}

#[derive(Debug, Default)]
pub(crate) struct Link {
    pub(crate) state: Mutex<LinkState>,
    pub(crate) changed: Condvar,
    /// Ends the link thread.
    pub(crate) stop: AtomicBool,
    /// The operator's stop ([`super::stop::Ur5eStop`]): the thread sends the program's stop mode
    /// instead of the command, and every wait returns.
    pub(crate) halted: Arc<AtomicBool>,
}

pub(crate) fn lock(l: &Link) -> MutexGuard<'_, LinkState> {
    l.state.lock().unwrap_or_else(|e| e.into_inner())
}

impl Link {
    /// A link whose motion stops while `halted` is set.
    pub(crate) fn new(halted: Arc<AtomicBool>) -> Self {
        Self {
            halted,
            ..Self::default()
        }
    }

    /// Whether the operator's stop is in force.
    pub(crate) fn halted(&self) -> bool {
        self.halted.load(Ordering::SeqCst)
    }

    /// Waits (I/O wait on the controller's packages) until `done` holds or the deadline passes;
    /// returns false at once when a stop is in force (the caller checks [`Link::halted`]).
    pub(crate) fn wait_until(
        &self,
        timeout: Duration,
        mut done: impl FnMut(&LinkState) -> bool,
    ) -> bool {
        let deadline = Instant::now() + timeout;
        let mut g = lock(self);
        loop {
            if done(&g) {
                return true;
            }
            if self.halted() {
                return false;
            }
            let now = Instant::now();
            if now >= deadline {
                return false;
            }
            g = self
                .changed
                .wait_timeout(g, deadline - now)
                .unwrap_or_else(|e| e.into_inner())
                .0;
        }
    }
}

/// Why the latest controller state may not be acted on: none arrived for longer than
/// `late_after` (the link thread flags the same gap as "packages late"; this also catches a
/// link that stopped without saying so).
pub(crate) fn stale(
    received_at: Option<Instant>,
    now: Instant,
    late_after: Duration,
) -> Option<String> {
    let age = now.saturating_duration_since(received_at?);
    (age > late_after).then(|| format!("no RTDE state for {} ms", age.as_millis()))
}

/// Settings of the link thread.
#[derive(Debug, Clone, Copy)]
pub(crate) struct LinkConfig {
    pub(crate) frequency: f64,
    pub(crate) max_tcp_speed: f64,
    pub(crate) max_rot_speed: f64,
    pub(crate) late_after: Duration,
}

fn decode(values: &[Value]) -> ArmState {
    let f = |i: usize| values.get(i).and_then(Value::as_f64).unwrap_or(0.0);
    let v6 = |i: usize| values.get(i).and_then(Value::as_vec6).unwrap_or([0.0; 6]);
    let int = |i: usize| values.get(i).and_then(Value::as_i64).unwrap_or(0);
    ArmState {
        timestamp: f(0),
        q: v6(1),
        qd: v6(2),
        tcp: v6(3),
        robot_mode: int(4) as i32,
        safety_mode: int(5) as i32,
        runtime_state: int(6) as u32,
        robot_status_bits: int(7) as u32,
        safety_status_bits: int(8) as u32,
        digital_outputs: int(9) as u64,
        digital_inputs: int(10) as u64,
        ack: int(11) as i32,
        program_status: int(12) as i32,
    }
}

/// Rotation-vector step towards a goal at most `max_angle` (via quaternion slerp).
fn rotate_towards(from: [f64; 3], to: [f64; 3], max_angle: f64) -> [f64; 3] {
    use sadp_robot::kinematics::{axis_angle_to_quaternion, quaternion_to_axis_angle};
    let a = axis_angle_to_quaternion(from);
    let mut b = axis_angle_to_quaternion(to);
    let mut dot: f64 = a.iter().zip(&b).map(|(x, y)| x * y).sum();
    if dot < 0.0 {
        b = b.map(|v| -v);
        dot = -dot;
    }
    let angle = 2.0 * dot.min(1.0).acos();
    if angle <= max_angle || angle < 1e-9 {
        return to;
    }
    let f = max_angle / angle;
    let theta = dot.min(1.0).acos();
    let (wa, wb) = (
        ((1.0 - f) * theta).sin() / theta.sin(),
        (f * theta).sin() / theta.sin(),
    );
    let q: [f64; 4] = std::array::from_fn(|i| a[i] * wa + b[i] * wb);
    quaternion_to_axis_angle(q)
}

/// The target registers for this cycle and the new `sent` servo pose.
///
/// Convention: `LinkState::sent` is always a TCP *pose* `[x, y, z, rx, ry, rz]` (base frame,
/// UR rotation vector), and only exists while servoing to a pose. In every other mode the goal
/// registers carry something else (moveJ: joint angles) or nothing the interpolation may start
/// from, so `sent` is `None` and the next servo interpolation starts at the actual TCP. (It used
/// to keep a moveJ goal: the first servo target after `reset`'s moveJ then started from the
/// joint vector read as a pose, and the controller had no IK solution for it.)
pub(crate) fn next_target(
    sent: Option<[f64; 6]>,
    cmd: &Command,
    arm: &ArmState,
    cfg: &LinkConfig,
    dt: f64,
) -> ([f64; 6], Option<[f64; 6]>) {
    if cmd.mode != script::MODE_SERVO_POSE {
        return (cmd.goal, None);
    }
    let from = sent.unwrap_or(arm.tcp);
    let p = step_towards(
        [from[0], from[1], from[2]],
        [cmd.goal[0], cmd.goal[1], cmd.goal[2]],
        cfg.max_tcp_speed * dt,
    );
    let r = rotate_towards(
        [from[3], from[4], from[5]],
        [cmd.goal[3], cmd.goal[4], cmd.goal[5]],
        cfg.max_rot_speed * dt,
    );
    let target = [p[0], p[1], p[2], r[0], r[1], r[2]];
    (target, Some(target))
}

fn inputs_for(cmd: &Command, target: [f64; 6], gripper: &dyn GripperAdapter) -> Vec<Value> {
    let mut v = vec![Value::Int32(cmd.mode), Value::Int32(cmd.seq)];
    v.extend(target.iter().map(|x| Value::Double(*x)));
    v.extend(
        [cmd.lookahead, cmd.gain, cmd.speed, cmd.accel]
            .iter()
            .map(|x| Value::Double(*x)),
    );
    v.extend(gripper.input_values(cmd.gripper));
    v
}

/// Runs the link on its own thread until `link.stop` or a connection fault.
pub(crate) fn spawn(
    mut client: RtdeClient,
    recipe: Recipe,
    gripper: Box<dyn GripperAdapter>,
    link: Arc<Link>,
    cfg: LinkConfig,
) -> JoinHandle<()> {
    std::thread::spawn(move || {
        let endpoint = client.endpoint().to_owned();
        let _ = client.set_read_timeout(cfg.late_after);
        let dt = 1.0 / cfg.frequency;
        while !link.stop.load(Ordering::SeqCst) {
            let event = client.receive();
            let mut g = lock(&link);
            match event {
                Ok(RtdeEvent::Data(pkg)) => {
                    let arm = decode(&pkg.values);
                    g.packages += 1;
                    if let Some((seq, t0)) = g.pending_seq
                        && arm.ack == seq
                    {
                        let rtt = t0.elapsed().as_secs_f64();
                        if g.round_trips.len() < 100_000 {
                            g.round_trips.push(rtt);
                        }
                        g.pending_seq = None;
                    }
                    g.arm = Some(arm);
                    g.received_at = Some(Instant::now());
                    if let (Some(sent), Some(c)) = (g.sent, g.command)
                        && c.mode == script::MODE_SERVO_POSE
                        && arm.program_status == script::STATUS_SERVOING
                    {
                        {
                            let e = (0..3).map(|i| (sent[i] - arm.tcp[i]).powi(2)).sum::<f64>();
                            let e = e.sqrt();
                            g.tracking_sum += e;
                            g.tracking_max = g.tracking_max.max(e);
                            g.tracking_n += 1;
                        }
                    }
                    let Some(mut cmd) = g.command else {
                        drop(g);
                        link.changed.notify_all();
                        continue;
                    };
                    if link.halted() {
                        // The operator's stop wins over whatever the robot asked: the program
                        // interrupts a move or a servo target for it.
                        cmd.mode = script::MODE_STOP;
                        cmd.goal = arm.tcp;
                        g.sent = None;
                    }
                    let (target, sent) = next_target(g.sent, &cmd, &arm, &cfg, dt);
                    g.sent = sent;
                    if g.pending_seq.is_none() && arm.ack != cmd.seq {
                        g.pending_seq = Some((cmd.seq, Instant::now()));
                    }
                    drop(g);
                    let values = inputs_for(&cmd, target, gripper.as_ref());
                    if let Err(e) = client.send_inputs(&recipe, &values) {
                        fail(&link, format!("{e}"));
                        return;
                    }
                    link.changed.notify_all();
                }
                Ok(RtdeEvent::Text { message, .. }) => {
                    g.last_text = Some(message);
                }
                Err(RtdeError::Protocol {
                    source: super::protocol::ProtocolError::TimedOut,
                    ..
                }) => {
                    // Before the first package this is still connection set-up, not lateness.
                    if g.fault.is_none() && g.arm.is_some() {
                        g.fault = Some(format!(
                            "RTDE packages late: none from {endpoint} for {} ms; motion held",
                            cfg.late_after.as_millis()
                        ));
                    }
                    drop(g);
                    link.changed.notify_all();
                }
                Err(e) => {
                    drop(g);
                    let reason = match &e {
                        RtdeError::Protocol { source, .. } => source.to_string(),
                        other => other.to_string(),
                    };
                    fail(
                        &link,
                        format!("connection to RTDE {endpoint} lost: {reason}"),
                    );
                    client.close();
                    return;
                }
            }
        }
        client.close();
    })
}

fn fail(link: &Link, why: String) {
    let mut g = lock(link);
    if g.fault.is_none()
        || g.fault
            .as_deref()
            .is_some_and(|f| f.starts_with("RTDE packages late"))
    {
        g.fault = Some(why);
    }
    drop(g);
    link.stop.store(true, Ordering::SeqCst);
    link.changed.notify_all();
}

/// Sets up the link's recipes on a fresh connection and starts synchronisation.
pub(crate) fn setup(
    client: &mut RtdeClient,
    frequency: f64,
    gripper: &dyn GripperAdapter,
) -> Result<Recipe, RtdeError> {
    client.negotiate_protocol_version()?;
    client.controller_version()?;
    client.setup_outputs(&OUTPUTS, frequency)?;
    let mut names: Vec<&str> = INPUTS.to_vec();
    names.extend(gripper.input_names());
    let recipe = client.setup_inputs(&names)?;
    client.start()?;
    Ok(recipe)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cmd(mode: i32, goal: [f64; 6]) -> Command {
        Command {
            mode,
            seq: 1,
            goal,
            lookahead: 0.1,
            gain: 300.0,
            speed: 0.25,
            accel: 1.2,
            gripper: 1.0,
        }
    }

    #[test]
    fn a_controller_state_older_than_the_late_threshold_is_stale() {
        let t0 = Instant::now();
        let late = Duration::from_millis(100);
        assert_eq!(stale(Some(t0), t0 + Duration::from_millis(50), late), None);
        assert_eq!(
            stale(Some(t0), t0 + Duration::from_millis(350), late).as_deref(),
            Some("no RTDE state for 350 ms")
        );
        assert_eq!(stale(None, t0, late), None, "no state yet is another error");
    }

    #[test]
    fn servo_interpolation_starts_at_the_actual_tcp_after_a_joint_move() {
        let cfg = LinkConfig {
            frequency: 500.0,
            max_tcp_speed: 0.25,
            max_rot_speed: 1.0,
            late_after: Duration::from_millis(100),
        };
        let dt = 1.0 / cfg.frequency;
        // The TCP of the emulator's home joints (flange, tool down).
        let tcp = [-0.4919, -0.1333, 0.4879, 2.2214, 2.2214, 0.0];
        let arm = ArmState {
            tcp,
            ..ArmState::default()
        };
        let home_q = sadp_robot::kinematics::HOME_Q;
        // moveJ: the goal registers carry joints; nothing servo-related is remembered.
        let (target, sent) = next_target(None, &cmd(script::MODE_MOVE_J, home_q), &arm, &cfg, dt);
        assert_eq!(target, home_q);
        assert_eq!(sent, None);
        // Holding the pose after the move: the first servo target is the TCP itself, not a step
        // from the joint vector towards it.
        let (target, sent) = next_target(sent, &cmd(script::MODE_SERVO_POSE, tcp), &arm, &cfg, dt);
        assert_eq!(target, tcp);
        assert_eq!(sent, Some(tcp));
        // A servo goal 1 cm away is approached at the speed limit from the last sent pose.
        let goal = [tcp[0] + 0.01, tcp[1], tcp[2], tcp[3], tcp[4], tcp[5]];
        let (target, sent) = next_target(sent, &cmd(script::MODE_SERVO_POSE, goal), &arm, &cfg, dt);
        assert!(
            (target[0] - (tcp[0] + cfg.max_tcp_speed * dt)).abs() < 1e-12,
            "{target:?}"
        );
        assert_eq!(sent, Some(target));
    }
}
