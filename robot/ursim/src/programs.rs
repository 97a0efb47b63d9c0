//! The URScript programs the emulator can run. It does not interpret URScript: it recognises a
//! program by its header and runs a native equivalent of its register protocol.
//! - ur_rtde's `rtde_control` script (command in `input_int_register_{off}`, arguments in
//!   `input_double_register_{off}…`, handshake 1 ready / 2 done on `output_int_register_{off}`;
//!   real-time commands only re-signal ready).
//! - our `sadp_servo` program (robot/ur5e/src/sadp_servo.script, protocol in `sadp_ur5e::script`).
//! - anything else: accepted, runs for one cycle and ends.

use sadp_ur5e::script as sadp;

use super::motion::{Motion, MotionEvent};
use super::state::{Controller, Watchdog, pose6_to_transform, safety_mode, transform_to_pose6};

/// A loaded program.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum Program {
    UrRtde(UrRtdeControl),
    Sadp(SadpServo),
    Other { name: String, ran: bool },
}

/// Finds `global NAME = <int>` in a script header.
fn global_int(text: &str, name: &str) -> Option<usize> {
    let key = format!("global {name} =");
    let at = text.find(&key)? + key.len();
    let digits: String = text[at..]
        .trim_start()
        .chars()
        .take_while(|c| c.is_ascii_digit())
        .collect();
    digits.parse().ok()
}

/// Reads `rtde_set_watchdog("var", freq, …)` from a script, if any.
fn watchdog_of(text: &str) -> Option<Watchdog> {
    let at = text.find("rtde_set_watchdog(\"")? + "rtde_set_watchdog(\"".len();
    let rest = &text[at..];
    let end = rest.find('"')?;
    let variable = rest[..end].to_owned();
    let after = rest[end + 1..].trim_start().strip_prefix(',')?.trim_start();
    let num: String = after
        .chars()
        .take_while(|c| c.is_ascii_digit() || *c == '.')
        .collect();
    Some(Watchdog {
        variable,
        min_frequency: num.parse().ok()?,
    })
}

impl Program {
    /// Recognises a program; `None` for secondary programs (`sec …`) or no program at all.
    pub(crate) fn detect(text: &str) -> Option<(Program, String)> {
        let def = text
            .lines()
            .map(str::trim_start)
            .find(|l| l.starts_with("def ") || l.starts_with("sec "))?;
        if def.starts_with("sec ") {
            return None;
        }
        let name: String = def[4..]
            .chars()
            .take_while(|c| c.is_alphanumeric() || *c == '_')
            .collect();
        let prog = if text.contains("def rtde_control():") || text.contains("RTDE Control Script") {
            Program::UrRtde(UrRtdeControl {
                off_i: global_int(text, "reg_offset_int").unwrap_or(0).min(24),
                off_f: global_int(text, "reg_offset_float").unwrap_or(0).min(24),
                executing: false,
                blocked: false,
            })
        } else if text.contains(sadp::PROGRAM_HEADER) {
            Program::Sadp(SadpServo {
                watchdog: watchdog_of(text),
                last_seq: 0,
                moving: false,
                start_seq: 0,
                armed: false,
            })
        } else {
            Program::Other {
                name: name.clone(),
                ran: false,
            }
        };
        Some((prog, name))
    }

    /// Called when the program starts running.
    pub(crate) fn on_start(&mut self, ctl: &mut Controller) {
        ctl.motion = Motion::Hold;
        match self {
            Program::UrRtde(p) => {
                p.executing = false;
                p.blocked = false;
                ctl.out_int[p.off_i] = 0;
            }
            Program::Sadp(p) => {
                p.last_seq = ctl.in_int[sadp::REG_SEQ];
                p.start_seq = p.last_seq;
                p.armed = false;
                p.moving = false;
                ctl.out_int[sadp::REG_ACK] = p.last_seq;
                ctl.out_int[sadp::REG_STATUS] = sadp::STATUS_IDLE;
                ctl.watchdog = p.watchdog.clone();
                if let Some(w) = &ctl.watchdog {
                    ctl.input_seen.insert(w.variable.clone(), ctl.time);
                }
            }
            Program::Other { ran, .. } => *ran = false,
        }
    }

    /// One controller cycle of the program (after the arm moved, with what the motion reported).
    pub(crate) fn step(&mut self, ctl: &mut Controller, event: Option<MotionEvent>) {
        if let Some(MotionEvent::IkFailed(why)) = &event {
            let msg = format!("inverse kinematics failed during a linear move: {why}");
            ctl.stop_program(&msg);
            return;
        }
        match self {
            Program::UrRtde(p) => p.step(ctl, event),
            Program::Sadp(p) => p.step(ctl, event),
            Program::Other { ran, name } => {
                if *ran {
                    let msg = format!("program {name} finished");
                    ctl.stop_program(&msg);
                }
                *ran = true;
            }
        }
    }
}

/// ur_rtde's control script, emulated.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct UrRtdeControl {
    off_i: usize,
    off_f: usize,
    executing: bool,
    /// A blocking move is running; `signal_done` when it arrives.
    blocked: bool,
}

const RT_COMMANDS: [i32; 16] = [24, 11, 9, 10, 6, 25, 26, 27, 38, 58, 66, 67, 68, 69, 70, 71];

impl UrRtdeControl {
    fn f(&self, ctl: &Controller, i: usize) -> f64 {
        ctl.in_double[(self.off_f + i).min(47)]
    }
    fn f6(&self, ctl: &Controller, i: usize) -> [f64; 6] {
        std::array::from_fn(|k| self.f(ctl, i + k))
    }
    fn write_out(&self, ctl: &mut Controller, i: usize, v: [f64; 6]) {
        for (k, x) in v.iter().enumerate() {
            ctl.out_double[(self.off_f + i + k).min(47)] = *x;
        }
    }
    fn signal(&self, ctl: &mut Controller, v: i32) {
        ctl.out_int[self.off_i] = v;
    }

    fn step(&mut self, ctl: &mut Controller, event: Option<MotionEvent>) {
        if self.blocked {
            if event == Some(MotionEvent::Arrived) || ctl.motion == Motion::Hold {
                self.blocked = false;
                self.signal(ctl, 2);
            }
            return;
        }
        let cmd = ctl.in_int[self.off_i];
        if RT_COMMANDS.contains(&cmd) {
            self.process(ctl, cmd);
            if ctl.program_running {
                self.signal(ctl, 1);
            }
        } else if cmd == 0 {
            self.executing = false;
            self.signal(ctl, 1);
        } else if !self.executing {
            self.executing = true;
            self.process(ctl, cmd);
            if ctl.program_running && !self.blocked && cmd != 255 {
                self.signal(ctl, 2);
            }
        }
    }

    fn ik(&self, ctl: &mut Controller, pose: [f64; 6]) -> Option<[f64; 6]> {
        match ctl.kin.inverse_nearest(&pose6_to_transform(&pose), &ctl.q) {
            Ok(q) => Some(q),
            Err(e) => {
                let msg = format!("get_inverse_kin({pose:?}) failed: {e}");
                ctl.stop_program(&msg);
                None
            }
        }
    }

    fn process(&mut self, ctl: &mut Controller, cmd: i32) {
        let async_move = ctl.in_int[(self.off_i + 1).min(47)] == 1;
        match cmd {
            1..=4 => {
                let (v, a) = (self.f(ctl, 6), self.f(ctl, 7));
                let target = self.f6(ctl, 0);
                ctl.motion = match cmd {
                    1 => Motion::move_j(ctl.q, target, v, a),
                    2 => match self.ik(ctl, target) {
                        Some(q) => Motion::move_j(ctl.q, q, v, a),
                        None => return,
                    },
                    3 => Motion::move_l(ctl.kin.forward(&ctl.q), pose6_to_transform(&target), v, a),
                    _ => Motion::move_l(ctl.kin.forward(&ctl.q), ctl.kin.forward(&target), v, a),
                };
                self.blocked = !async_move;
            }
            11 | 24 => {
                let target = self.f6(ctl, 0);
                let q = if cmd == 24 {
                    match self.ik(ctl, target) {
                        Some(q) => q,
                        None => return,
                    }
                } else {
                    target
                };
                ctl.motion = Motion::Servo {
                    target: q,
                    lookahead: self.f(ctl, 9).clamp(0.03, 0.2),
                    gain: self.f(ctl, 10).clamp(100.0, 2000.0),
                };
            }
            9 | 10 => {
                let (want, accel) = (self.f6(ctl, 0), self.f(ctl, 6));
                let accel = if accel.is_finite() && accel > 0.0 {
                    accel
                } else {
                    0.5
                };
                ctl.motion = if cmd == 9 {
                    Motion::SpeedJ { qd: want, accel }
                } else {
                    Motion::SpeedL {
                        xd: want,
                        accel: super::motion::MAX_JOINT_ACCEL,
                    }
                };
            }
            15 | 16 | 33 | 34 => {
                let d = self.f(ctl, 0);
                ctl.motion = Motion::Stop {
                    decel: if d.is_finite() && d > 0.0 { d } else { 10.0 },
                };
            }
            31 => super::faults::protective_stop(ctl, "protective_stop() called by the program"),
            35 => {
                ctl.watchdog = Some(Watchdog {
                    variable: format!("input_int_register_{}", self.off_i),
                    min_frequency: self.f(ctl, 0),
                });
                let v = format!("input_int_register_{}", self.off_i);
                ctl.input_seen.insert(v, ctl.time);
            }
            30 | 46 => {
                let pose = self.f6(ctl, 0);
                let near = if cmd == 30 { self.f6(ctl, 6) } else { ctl.q };
                match ctl.kin.inverse_nearest(&pose6_to_transform(&pose), &near) {
                    Ok(q) => self.write_out(ctl, 0, q),
                    Err(e) => {
                        let msg = format!("get_inverse_kin({pose:?}) failed: {e}");
                        ctl.stop_program(&msg);
                    }
                }
            }
            43 | 44 => {
                let q = if cmd == 44 { self.f6(ctl, 0) } else { ctl.q };
                let pose = transform_to_pose6(&ctl.kin.forward(&q));
                self.write_out(ctl, 0, pose);
            }
            47 => {
                let steady = ctl.qd.iter().all(|v| v.abs() < 1e-4);
                ctl.out_int[(self.off_i + 1).min(47)] = i32::from(steady);
            }
            255 => ctl.stop_program("stop script command (255) received"),
            _ => {}
        }
    }
}

/// Our servo program, emulated (protocol documented in `ur5e::script`).
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct SadpServo {
    watchdog: Option<Watchdog>,
    last_seq: i32,
    moving: bool,
    /// The sequence number in the registers when the program started; servoing waits for
    /// another one (`armed`): the registers still hold what an earlier program was sent.
    start_seq: i32,
    armed: bool,
}

impl SadpServo {
    fn step(&mut self, ctl: &mut Controller, event: Option<MotionEvent>) {
        let mode = ctl.in_int[sadp::REG_MODE];
        let seq = ctl.in_int[sadp::REG_SEQ];
        let target: [f64; 6] = std::array::from_fn(|i| ctl.in_double[sadp::REG_TARGET + i]);
        self.armed |= seq != self.start_seq;
        if self.moving {
            if event == Some(MotionEvent::Arrived) || ctl.motion == Motion::Hold {
                self.moving = false;
                ctl.out_int[sadp::REG_STATUS] = sadp::STATUS_ARRIVED;
            }
            if mode != sadp::MODE_STOP {
                return;
            }
        }
        let lookahead = ctl.in_double[sadp::REG_LOOKAHEAD];
        let gain = ctl.in_double[sadp::REG_GAIN];
        let servo = |q| Motion::Servo {
            target: q,
            lookahead: if lookahead > 0.0 {
                lookahead.clamp(0.03, 0.2)
            } else {
                0.1
            },
            gain: if gain > 0.0 {
                gain.clamp(100.0, 2000.0)
            } else {
                300.0
            },
        };
        match mode {
            sadp::MODE_SERVO_POSE if self.armed => {
                match ctl
                    .kin
                    .inverse_nearest(&pose6_to_transform(&target), &ctl.q)
                {
                    Ok(q) => {
                        ctl.motion = servo(q);
                        ctl.out_int[sadp::REG_STATUS] = sadp::STATUS_SERVOING;
                    }
                    Err(_) => ctl.out_int[sadp::REG_STATUS] = sadp::STATUS_NO_IK,
                }
            }
            sadp::MODE_SERVO_JOINTS if self.armed => {
                ctl.motion = servo(target);
                ctl.out_int[sadp::REG_STATUS] = sadp::STATUS_SERVOING;
            }
            sadp::MODE_MOVE_L | sadp::MODE_MOVE_J if seq != self.last_seq => {
                let (v, a) = (
                    ctl.in_double[sadp::REG_SPEED],
                    ctl.in_double[sadp::REG_ACCEL],
                );
                if mode == sadp::MODE_MOVE_L {
                    let start = ctl.kin.forward(&ctl.q);
                    ctl.motion = Motion::move_l(start, pose6_to_transform(&target), v, a);
                } else {
                    ctl.motion = Motion::move_j(ctl.q, target, v, a);
                }
                self.moving = true;
                ctl.out_int[sadp::REG_STATUS] = sadp::STATUS_MOVING;
            }
            sadp::MODE_STOP => {
                if !matches!(ctl.motion, Motion::Hold | Motion::Stop { .. }) {
                    ctl.motion = Motion::Stop { decel: 10.0 };
                }
                self.moving = false;
                ctl.out_int[sadp::REG_STATUS] = sadp::STATUS_IDLE;
            }
            _ => {}
        }
        self.last_seq = seq;
        ctl.out_int[sadp::REG_ACK] = seq;
        if ctl.safety_mode != safety_mode::NORMAL {
            ctl.motion = Motion::Stop { decel: 10.0 };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn detects_programs_and_reads_offsets_and_watchdog() {
        let ur = "def rtde_control():\n  global reg_offset_float = 24\n  global reg_offset_int = 24\nend\n";
        match Program::detect(ur) {
            Some((Program::UrRtde(p), name)) => {
                assert_eq!((p.off_i, p.off_f), (24, 24));
                assert_eq!(name, "rtde_control");
            }
            other => panic!("{other:?}"),
        }
        let ours = sadp_ur5e::script::program_text();
        match Program::detect(&ours) {
            Some((Program::Sadp(p), _)) => {
                let w = p.watchdog.unwrap();
                assert_eq!(w.variable, "input_int_register_24");
                assert!(w.min_frequency >= 1.0);
            }
            other => panic!("{other:?}"),
        }
        assert!(Program::detect("sec blink():\n  sleep(1)\nend\n").is_none());
        assert!(matches!(
            Program::detect("def hello():\n textmsg(\"hi\")\nend\n"),
            Some((Program::Other { .. }, _))
        ));
    }

    /// The registers outlive a program: a servo target sent before a protective stop is still
    /// there when recovery starts the program again, and must not move the arm.
    #[test]
    fn a_restarted_servo_program_ignores_the_registers_of_the_last_one() {
        let ours = sadp_ur5e::script::program_text();
        let Some((mut program, _)) = Program::detect(&ours) else {
            panic!("our program is detected");
        };
        let mut ctl = Controller::new([0.0, -1.57, 1.57, -1.57, -1.57, 0.0], 5.0);
        let tcp = ctl.tcp_pose6(&ctl.q);
        ctl.in_int[sadp::REG_MODE] = sadp::MODE_SERVO_POSE;
        ctl.in_int[sadp::REG_SEQ] = 7;
        for (i, v) in tcp.iter().enumerate() {
            ctl.in_double[sadp::REG_TARGET + i] = *v + if i == 1 { 0.05 } else { 0.0 };
        }
        program.on_start(&mut ctl);
        for _ in 0..5 {
            program.step(&mut ctl, None);
        }
        assert_eq!(
            ctl.motion,
            Motion::Hold,
            "stale servo registers move nothing"
        );
        assert_eq!(ctl.out_int[sadp::REG_STATUS], sadp::STATUS_IDLE);
        assert_eq!(ctl.out_int[sadp::REG_ACK], 7);
        // The first command sent to this program (a new sequence number) servos.
        ctl.in_int[sadp::REG_SEQ] = 8;
        program.step(&mut ctl, None);
        assert!(
            matches!(ctl.motion, Motion::Servo { .. }),
            "{:?}",
            ctl.motion
        );
        assert_eq!(ctl.out_int[sadp::REG_STATUS], sadp::STATUS_SERVOING);
        // Joint servoing follows the same rule.
        ctl.in_int[sadp::REG_MODE] = sadp::MODE_SERVO_JOINTS;
        program.on_start(&mut ctl);
        ctl.motion = Motion::Hold;
        program.step(&mut ctl, None);
        assert_eq!(ctl.motion, Motion::Hold);
    }
}
