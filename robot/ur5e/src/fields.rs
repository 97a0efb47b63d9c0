//! RTDE field types and values (big-endian on the wire), and the controller's variable table:
//! which names exist as outputs or inputs and with which type (UR's RTDE guide, e-Series 5.x).

use std::fmt;

/// An RTDE field type as named in setup replies.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum FieldType {
    Bool,
    Uint8,
    Uint32,
    Uint64,
    Int32,
    Double,
    Vector3d,
    Vector6d,
    Vector6Int32,
    Vector6Uint32,
}

impl FieldType {
    /// The name used on the wire (`DOUBLE`, `VECTOR6D`, …).
    pub fn name(self) -> &'static str {
        match self {
            Self::Bool => "BOOL",
            Self::Uint8 => "UINT8",
            Self::Uint32 => "UINT32",
            Self::Uint64 => "UINT64",
            Self::Int32 => "INT32",
            Self::Double => "DOUBLE",
            Self::Vector3d => "VECTOR3D",
            Self::Vector6d => "VECTOR6D",
            Self::Vector6Int32 => "VECTOR6INT32",
            Self::Vector6Uint32 => "VECTOR6UINT32",
        }
    }

    /// Parses a wire type name; `None` for `NOT_FOUND`, `IN_USE` or anything unknown.
    pub fn from_name(name: &str) -> Option<Self> {
        Some(match name {
            "BOOL" => Self::Bool,
            "UINT8" => Self::Uint8,
            "UINT32" => Self::Uint32,
            "UINT64" => Self::Uint64,
            "INT32" => Self::Int32,
            "DOUBLE" => Self::Double,
            "VECTOR3D" => Self::Vector3d,
            "VECTOR6D" => Self::Vector6d,
            "VECTOR6INT32" => Self::Vector6Int32,
            "VECTOR6UINT32" => Self::Vector6Uint32,
            _ => return None,
        })
    }

    /// Encoded size in bytes.
    pub fn size(self) -> usize {
        match self {
            Self::Bool | Self::Uint8 => 1,
            Self::Uint32 | Self::Int32 => 4,
            Self::Uint64 | Self::Double => 8,
            Self::Vector3d => 24,
            Self::Vector6d => 48,
            Self::Vector6Int32 | Self::Vector6Uint32 => 24,
        }
    }

    /// The zero value of this type.
    pub fn zero(self) -> Value {
        match self {
            Self::Bool => Value::Bool(false),
            Self::Uint8 => Value::Uint8(0),
            Self::Uint32 => Value::Uint32(0),
            Self::Uint64 => Value::Uint64(0),
            Self::Int32 => Value::Int32(0),
            Self::Double => Value::Double(0.0),
            Self::Vector3d => Value::Vector3d([0.0; 3]),
            Self::Vector6d => Value::Vector6d([0.0; 6]),
            Self::Vector6Int32 => Value::Vector6Int32([0; 6]),
            Self::Vector6Uint32 => Value::Vector6Uint32([0; 6]),
        }
    }
}

impl fmt::Display for FieldType {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// One field value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Value {
    Bool(bool),
    Uint8(u8),
    Uint32(u32),
    Uint64(u64),
    Int32(i32),
    Double(f64),
    Vector3d([f64; 3]),
    Vector6d([f64; 6]),
    Vector6Int32([i32; 6]),
    Vector6Uint32([u32; 6]),
}

impl Value {
    /// The type of this value.
    pub fn field_type(&self) -> FieldType {
        match self {
            Self::Bool(_) => FieldType::Bool,
            Self::Uint8(_) => FieldType::Uint8,
            Self::Uint32(_) => FieldType::Uint32,
            Self::Uint64(_) => FieldType::Uint64,
            Self::Int32(_) => FieldType::Int32,
            Self::Double(_) => FieldType::Double,
            Self::Vector3d(_) => FieldType::Vector3d,
            Self::Vector6d(_) => FieldType::Vector6d,
            Self::Vector6Int32(_) => FieldType::Vector6Int32,
            Self::Vector6Uint32(_) => FieldType::Vector6Uint32,
        }
    }

    /// Appends the big-endian encoding.
    pub fn encode(&self, out: &mut Vec<u8>) {
        match self {
            Self::Bool(v) => out.push(u8::from(*v)),
            Self::Uint8(v) => out.push(*v),
            Self::Uint32(v) => out.extend_from_slice(&v.to_be_bytes()),
            Self::Uint64(v) => out.extend_from_slice(&v.to_be_bytes()),
            Self::Int32(v) => out.extend_from_slice(&v.to_be_bytes()),
            Self::Double(v) => out.extend_from_slice(&v.to_be_bytes()),
            Self::Vector3d(v) => v
                .iter()
                .for_each(|x| out.extend_from_slice(&x.to_be_bytes())),
            Self::Vector6d(v) => v
                .iter()
                .for_each(|x| out.extend_from_slice(&x.to_be_bytes())),
            Self::Vector6Int32(v) => v
                .iter()
                .for_each(|x| out.extend_from_slice(&x.to_be_bytes())),
            Self::Vector6Uint32(v) => v
                .iter()
                .for_each(|x| out.extend_from_slice(&x.to_be_bytes())),
        }
    }

    /// Decodes one value of type `ty` from the front of `bytes`; `None` when too short.
    pub fn decode(ty: FieldType, bytes: &[u8]) -> Option<Value> {
        let b = bytes.get(..ty.size())?;
        let f8 = |i: usize| {
            let mut a = [0u8; 8];
            a.copy_from_slice(&b[i * 8..i * 8 + 8]);
            f64::from_be_bytes(a)
        };
        let u4 = |i: usize| {
            let mut a = [0u8; 4];
            a.copy_from_slice(&b[i * 4..i * 4 + 4]);
            u32::from_be_bytes(a)
        };
        Some(match ty {
            FieldType::Bool => Value::Bool(b[0] != 0),
            FieldType::Uint8 => Value::Uint8(b[0]),
            FieldType::Uint32 => Value::Uint32(u4(0)),
            FieldType::Uint64 => {
                let mut a = [0u8; 8];
                a.copy_from_slice(b);
                Value::Uint64(u64::from_be_bytes(a))
            }
            FieldType::Int32 => Value::Int32(u4(0) as i32),
            FieldType::Double => Value::Double(f8(0)),
            FieldType::Vector3d => Value::Vector3d([f8(0), f8(1), f8(2)]),
            FieldType::Vector6d => Value::Vector6d(std::array::from_fn(f8)),
            FieldType::Vector6Int32 => Value::Vector6Int32(std::array::from_fn(|i| u4(i) as i32)),
            FieldType::Vector6Uint32 => Value::Vector6Uint32(std::array::from_fn(u4)),
        })
    }

    /// The value as a float, for scalar numeric types.
    pub fn as_f64(&self) -> Option<f64> {
        match *self {
            Self::Bool(v) => Some(f64::from(u8::from(v))),
            Self::Uint8(v) => Some(f64::from(v)),
            Self::Uint32(v) => Some(f64::from(v)),
            Self::Uint64(v) => Some(v as f64),
            Self::Int32(v) => Some(f64::from(v)),
            Self::Double(v) => Some(v),
            _ => None,
        }
    }

    /// The value as an integer, for integer scalar types.
    pub fn as_i64(&self) -> Option<i64> {
        match *self {
            Self::Bool(v) => Some(i64::from(v)),
            Self::Uint8(v) => Some(i64::from(v)),
            Self::Uint32(v) => Some(i64::from(v)),
            Self::Uint64(v) => i64::try_from(v).ok(),
            Self::Int32(v) => Some(i64::from(v)),
            _ => None,
        }
    }

    /// The value as six floats (`VECTOR6D`).
    pub fn as_vec6(&self) -> Option<[f64; 6]> {
        match *self {
            Self::Vector6d(v) => Some(v),
            _ => None,
        }
    }
}

fn register_index(name: &str, prefix: &str, max: usize) -> bool {
    name.strip_prefix(prefix)
        .and_then(|i| i.parse::<usize>().ok())
        .is_some_and(|i| i < max && !name[prefix.len()..].starts_with('+'))
}

/// The type of a controller output variable, `None` if the controller has no such output.
pub fn output_type(name: &str) -> Option<FieldType> {
    use FieldType::*;
    Some(match name {
        "timestamp"
        | "actual_execution_time"
        | "speed_scaling"
        | "target_speed_fraction"
        | "actual_momentum"
        | "actual_main_voltage"
        | "actual_robot_voltage"
        | "actual_robot_current"
        | "standard_analog_input0"
        | "standard_analog_input1"
        | "standard_analog_output0"
        | "standard_analog_output1"
        | "io_current"
        | "tool_analog_input0"
        | "tool_analog_input1"
        | "tool_output_current"
        | "tool_temperature"
        | "tcp_force_scalar"
        | "payload"
        | "script_control_line_double"
        | "joint_position_deviation_ratio"
        | "collision_detection_ratio" => Double,
        "target_q"
        | "target_qd"
        | "target_qdd"
        | "target_current"
        | "target_moment"
        | "actual_q"
        | "actual_qd"
        | "actual_qdd"
        | "actual_current"
        | "actual_current_as_torque"
        | "actual_moment"
        | "joint_control_output"
        | "actual_TCP_pose"
        | "actual_TCP_speed"
        | "actual_TCP_force"
        | "target_TCP_pose"
        | "target_TCP_speed"
        | "joint_temperatures"
        | "actual_joint_voltage"
        | "ft_raw_wrench"
        | "payload_inertia" => Vector6d,
        "actual_tool_accelerometer" | "elbow_position" | "elbow_velocity" | "payload_cog" => {
            Vector3d
        }
        "joint_mode" => Vector6Int32,
        "robot_mode" | "safety_mode" | "safety_status" | "tool_output_voltage" => Int32,
        "actual_digital_input_bits" | "actual_digital_output_bits" => Uint64,
        "runtime_state"
        | "robot_status_bits"
        | "safety_status_bits"
        | "analog_io_types"
        | "script_control_line"
        | "output_bit_registers0_to_31"
        | "output_bit_registers32_to_63"
        | "input_bit_registers0_to_31"
        | "input_bit_registers32_to_63"
        | "speed_slider_mask" => Uint32,
        "tool_mode"
        | "tool_analog_input_types"
        | "tool_output_mode"
        | "tool_digital_output0_mode"
        | "tool_digital_output1_mode" => Uint8,
        n if register_index(n, "output_int_register_", 48)
            || register_index(n, "input_int_register_", 48) =>
        {
            Int32
        }
        n if register_index(n, "output_double_register_", 48)
            || register_index(n, "input_double_register_", 48) =>
        {
            Double
        }
        n if bit_register(n, "output_bit_register_") || bit_register(n, "input_bit_register_") => {
            Bool
        }
        _ => return None,
    })
}

fn bit_register(name: &str, prefix: &str) -> bool {
    name.strip_prefix(prefix)
        .and_then(|i| i.parse::<usize>().ok())
        .is_some_and(|i| (64..128).contains(&i))
}

/// The type of a controller input variable, `None` if the controller has no such input.
pub fn input_type(name: &str) -> Option<FieldType> {
    use FieldType::*;
    Some(match name {
        "speed_slider_mask" | "input_bit_registers0_to_31" | "input_bit_registers32_to_63" => {
            Uint32
        }
        "speed_slider_fraction" | "standard_analog_output_0" | "standard_analog_output_1" => Double,
        "standard_digital_output_mask"
        | "standard_digital_output"
        | "configurable_digital_output_mask"
        | "configurable_digital_output"
        | "tool_digital_output_mask"
        | "tool_digital_output"
        | "standard_analog_output_mask"
        | "standard_analog_output_type" => Uint8,
        "external_force_torque" => Vector6d,
        n if register_index(n, "input_int_register_", 48) => Int32,
        n if register_index(n, "input_double_register_", 48) => Double,
        n if bit_register(n, "input_bit_register_") => Bool,
        _ => return None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_round_trip_big_endian() {
        let values = [
            Value::Bool(true),
            Value::Uint8(7),
            Value::Uint32(0xdead_beef),
            Value::Uint64(1 << 40),
            Value::Int32(-5),
            Value::Double(-1.25),
            Value::Vector3d([1.0, 2.0, 3.0]),
            Value::Vector6d([1.0, 2.0, 3.0, 4.0, 5.0, 6.0]),
            Value::Vector6Int32([-1, 2, -3, 4, -5, 6]),
            Value::Vector6Uint32([1, 2, 3, 4, 5, 6]),
        ];
        for v in values {
            let mut buf = Vec::new();
            v.encode(&mut buf);
            assert_eq!(buf.len(), v.field_type().size());
            assert_eq!(Value::decode(v.field_type(), &buf), Some(v));
        }
        let mut buf = Vec::new();
        Value::Int32(1).encode(&mut buf);
        assert_eq!(buf, [0, 0, 0, 1]);
    }

    #[test]
    fn variable_table_knows_registers_and_rejects_unknown_names() {
        assert_eq!(
            output_type("output_int_register_47"),
            Some(FieldType::Int32)
        );
        assert_eq!(output_type("output_int_register_48"), None);
        assert_eq!(output_type("actual_TCP_pose"), Some(FieldType::Vector6d));
        assert_eq!(
            input_type("input_double_register_0"),
            Some(FieldType::Double)
        );
        assert_eq!(input_type("actual_q"), None);
        assert_eq!(input_type("input_bit_register_64"), Some(FieldType::Bool));
        assert_eq!(input_type("input_bit_register_63"), None);
        assert_eq!(FieldType::from_name("NOT_FOUND"), None);
    }
}
