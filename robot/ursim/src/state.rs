//! The emulated controller's state: joints, modes, safety, registers and digital outputs, and
//! how RTDE output variables are read from it and input variables written into it.

use sadp_robot::kinematics::{
    Transform, Ur5eKinematics, axis_angle_to_quaternion, quaternion_to_axis_angle,
};
use sadp_ur5e::fields::Value;

use super::motion::Motion;

/// Emulated time at power-up (URCL waits for `timestamp` ≥ 40 s before it trusts a controller).
pub(crate) const BOOT_TIME: f64 = 42.0;
/// The controller cycle (500 Hz).
pub(crate) const CYCLE: f64 = 0.002;

pub(crate) mod robot_mode {
    pub(crate) const POWER_OFF: i32 = 3;
    pub(crate) const IDLE: i32 = 5;
    pub(crate) const RUNNING: i32 = 7;
}

pub(crate) mod safety_mode {
    pub(crate) const NORMAL: i32 = 1;
    pub(crate) const PROTECTIVE_STOP: i32 = 3;
    pub(crate) const ROBOT_EMERGENCY_STOP: i32 = 7;
}

pub(crate) mod runtime_state {
    pub(crate) const STOPPED: u32 = 1;
    pub(crate) const PLAYING: u32 = 2;
}

/// An RTDE input watchdog set by the running program (`rtde_set_watchdog`).
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Watchdog {
    pub(crate) variable: String,
    pub(crate) min_frequency: f64,
}

/// Everything the controller knows, advanced one 2 ms cycle at a time.
#[derive(Debug)]
pub(crate) struct Controller {
    pub(crate) kin: Ur5eKinematics,
    pub(crate) time: f64,
    pub(crate) q: [f64; 6],
    pub(crate) qd: [f64; 6],
    pub(crate) target_q: [f64; 6],
    pub(crate) motion: Motion,
    pub(crate) robot_mode: i32,
    pub(crate) safety_mode: i32,
    pub(crate) program_running: bool,
    pub(crate) protective_stop_at: Option<f64>,
    pub(crate) unlock_delay: f64,
    pub(crate) estop_pressed: bool,
    pub(crate) in_int: [i32; 48],
    pub(crate) in_double: [f64; 48],
    pub(crate) in_bits: u128,
    pub(crate) out_int: [i32; 48],
    pub(crate) out_double: [f64; 48],
    pub(crate) out_bits: u128,
    pub(crate) digital_out: u8,
    pub(crate) tool_out: u8,
    pub(crate) speed_slider: f64,
    /// Last emulated time each input variable was written.
    pub(crate) input_seen: std::collections::HashMap<String, f64>,
    pub(crate) watchdog: Option<Watchdog>,
    /// Why the last program stopped (shown by `programState` and the control channel).
    pub(crate) last_stop_reason: Option<String>,
    pub(crate) gripper_opening: f64,
    /// The Robotiq gripper behind the URCap's ASCII server.
    pub(crate) robotiq: super::robotiq::Robotiq,
    /// Digital-output masks and values written this package; applied by `apply_outputs`.
    std_do: (u8, u8),
    tool_do: (u8, u8),
}

impl Controller {
    pub(crate) fn new(q: [f64; 6], unlock_delay: f64) -> Self {
        Self {
            kin: Ur5eKinematics::new(),
            time: BOOT_TIME,
            q,
            qd: [0.0; 6],
            target_q: q,
            motion: Motion::Hold,
            robot_mode: robot_mode::POWER_OFF,
            safety_mode: safety_mode::NORMAL,
            program_running: false,
            protective_stop_at: None,
            unlock_delay,
            estop_pressed: false,
            in_int: [0; 48],
            in_double: [0.0; 48],
            in_bits: 0,
            out_int: [0; 48],
            out_double: [0.0; 48],
            out_bits: 0,
            digital_out: 0,
            tool_out: 0,
            speed_slider: 1.0,
            input_seen: Default::default(),
            watchdog: None,
            last_stop_reason: None,
            gripper_opening: 1.0,
            robotiq: Default::default(),
            std_do: (0, 0),
            tool_do: (0, 0),
        }
    }

    /// True when motion is allowed: powered, brakes released, safety normal.
    pub(crate) fn can_move(&self) -> bool {
        self.robot_mode == robot_mode::RUNNING && self.safety_mode == safety_mode::NORMAL
    }

    pub(crate) fn runtime_state(&self) -> u32 {
        if self.program_running {
            runtime_state::PLAYING
        } else {
            runtime_state::STOPPED
        }
    }

    pub(crate) fn robot_status_bits(&self) -> u32 {
        let power = u32::from(self.robot_mode >= 4);
        let running = u32::from(self.program_running) << 1;
        power | running
    }

    pub(crate) fn safety_status_bits(&self) -> u32 {
        match self.safety_mode {
            safety_mode::NORMAL => 1,
            safety_mode::PROTECTIVE_STOP => 1 << 2,
            safety_mode::ROBOT_EMERGENCY_STOP => (1 << 6) | (1 << 7),
            _ => 0,
        }
    }

    /// Stops the program (motion decelerates to rest) and records why.
    pub(crate) fn stop_program(&mut self, reason: &str) {
        if self.program_running {
            self.last_stop_reason = Some(reason.to_owned());
        }
        self.program_running = false;
        self.watchdog = None;
        self.motion = Motion::Stop { decel: 10.0 };
    }

    /// TCP pose on the wire: position + rotation vector.
    pub(crate) fn tcp_pose6(&self, q: &[f64; 6]) -> [f64; 6] {
        transform_to_pose6(&self.kin.forward(q))
    }

    fn tcp_speed(&self) -> [f64; 6] {
        let dt = 1e-4;
        let next: [f64; 6] = std::array::from_fn(|i| self.q[i] + self.qd[i] * dt);
        let a = self.kin.forward(&self.q).translation;
        let b = self.kin.forward(&next).translation;
        [
            (b[0] - a[0]) / dt,
            (b[1] - a[1]) / dt,
            (b[2] - a[2]) / dt,
            0.0,
            0.0,
            0.0,
        ]
    }

    /// The value of an output variable, `None` if unknown.
    pub(crate) fn output(&self, name: &str) -> Option<Value> {
        use Value::*;
        Some(match name {
            "timestamp" => Double(self.time),
            "actual_q" => Vector6d(self.q),
            "target_q" => Vector6d(self.target_q),
            "actual_qd" | "target_qd" => Vector6d(self.qd),
            "actual_TCP_pose" => Vector6d(self.tcp_pose6(&self.q)),
            "target_TCP_pose" => Vector6d(self.tcp_pose6(&self.target_q)),
            "actual_TCP_speed" | "target_TCP_speed" => Vector6d(self.tcp_speed()),
            "robot_mode" => Int32(self.robot_mode),
            "safety_mode" | "safety_status" => Int32(self.safety_mode),
            "joint_mode" => Vector6Int32(
                [if self.robot_mode == robot_mode::RUNNING {
                    255
                } else {
                    253
                }; 6],
            ),
            "runtime_state" => Uint32(self.runtime_state()),
            "robot_status_bits" => Uint32(self.robot_status_bits()),
            "safety_status_bits" => Uint32(self.safety_status_bits()),
            "speed_scaling" | "target_speed_fraction" => Double(self.speed_slider),
            "actual_digital_output_bits" => {
                Uint64(u64::from(self.digital_out) | (u64::from(self.tool_out) << 16))
            }
            "actual_digital_input_bits" => Uint64(u64::from(self.gripper_opening < 0.05)),
            "joint_temperatures" => Vector6d([30.0; 6]),
            "actual_main_voltage" => Double(48.0),
            "actual_robot_voltage" => Double(48.0),
            "actual_joint_voltage" => Vector6d([48.0; 6]),
            "actual_execution_time" => Double(0.3),
            "payload" => Double(0.0),
            "output_bit_registers0_to_31" => Uint32(self.out_bits as u32),
            "output_bit_registers32_to_63" => Uint32((self.out_bits >> 32) as u32),
            "input_bit_registers0_to_31" => Uint32(self.in_bits as u32),
            "input_bit_registers32_to_63" => Uint32((self.in_bits >> 32) as u32),
            n => {
                if let Some(i) = reg(n, "output_int_register_") {
                    Int32(self.out_int[i])
                } else if let Some(i) = reg(n, "output_double_register_") {
                    Double(self.out_double[i])
                } else if let Some(i) = reg(n, "input_int_register_") {
                    Int32(self.in_int[i])
                } else if let Some(i) = reg(n, "input_double_register_") {
                    Double(self.in_double[i])
                } else if let Some(i) = bit(n, "output_bit_register_") {
                    Bool(self.out_bits >> i & 1 == 1)
                } else if let Some(i) = bit(n, "input_bit_register_") {
                    Bool(self.in_bits >> i & 1 == 1)
                } else {
                    // Every other known variable reads as its type's zero.
                    sadp_ur5e::fields::output_type(n)?.zero()
                }
            }
        })
    }

    /// Writes one input variable (from a client's data package).
    pub(crate) fn set_input(&mut self, name: &str, value: Value) {
        self.input_seen.insert(name.to_owned(), self.time);
        match (name, value) {
            ("standard_digital_output_mask", Value::Uint8(m)) => self.std_do.0 = m,
            ("standard_digital_output", Value::Uint8(v)) => self.std_do.1 = v,
            ("tool_digital_output_mask", Value::Uint8(m)) => self.tool_do.0 = m,
            ("tool_digital_output", Value::Uint8(v)) => self.tool_do.1 = v,
            ("speed_slider_fraction", Value::Double(v)) if v.is_finite() => {
                self.speed_slider = v.clamp(0.0, 1.0)
            }
            (n, Value::Int32(v)) => {
                if let Some(i) = reg(n, "input_int_register_") {
                    self.in_int[i] = v;
                }
            }
            (n, Value::Double(v)) => {
                if let Some(i) = reg(n, "input_double_register_") {
                    self.in_double[i] = v;
                }
            }
            (n, Value::Bool(v)) => {
                if let Some(i) = bit(n, "input_bit_register_") {
                    self.in_bits = (self.in_bits & !(1 << i)) | (u128::from(v) << i);
                }
            }
            (n, Value::Uint32(v)) => match n {
                "input_bit_registers0_to_31" => {
                    self.in_bits = (self.in_bits & !0xffff_ffff) | u128::from(v)
                }
                "input_bit_registers32_to_63" => {
                    self.in_bits = (self.in_bits & !(0xffff_ffff << 32)) | (u128::from(v) << 32)
                }
                _ => {}
            },
            _ => {}
        }
    }
}

impl Controller {
    /// Applies the digital outputs of the package just written (mask, then value).
    pub(crate) fn apply_outputs(&mut self) {
        let (m, v) = std::mem::take(&mut self.std_do);
        self.digital_out = (self.digital_out & !m) | (v & m);
        let (m, v) = std::mem::take(&mut self.tool_do);
        self.tool_out = (self.tool_out & !m) | (v & m);
    }
}

fn reg(name: &str, prefix: &str) -> Option<usize> {
    name.strip_prefix(prefix)?
        .parse::<usize>()
        .ok()
        .filter(|i| *i < 48)
}

fn bit(name: &str, prefix: &str) -> Option<usize> {
    name.strip_prefix(prefix)?
        .parse::<usize>()
        .ok()
        .filter(|i| (64..128).contains(i))
}

/// `[x, y, z, rx, ry, rz]` (rotation vector) → transform.
pub(crate) fn pose6_to_transform(p: &[f64; 6]) -> Transform {
    Transform::from_position_quaternion(
        [p[0], p[1], p[2]],
        axis_angle_to_quaternion([p[3], p[4], p[5]]),
    )
}

/// Transform → `[x, y, z, rx, ry, rz]`.
pub(crate) fn transform_to_pose6(t: &Transform) -> [f64; 6] {
    let pose = t.to_pose();
    let rv = quaternion_to_axis_angle(pose.orientation);
    [
        t.translation[0],
        t.translation[1],
        t.translation[2],
        rv[0],
        rv[1],
        rv[2],
    ]
}
