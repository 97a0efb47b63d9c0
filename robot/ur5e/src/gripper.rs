//! Gripper adapters: how a gripper command becomes RTDE inputs, and how the opening is read back.
//! The default drives a parallel gripper wired to a standard digital output (high = close).

use super::fields::Value;

/// A gripper driven through RTDE inputs.
pub trait GripperAdapter: Send + std::fmt::Debug {
    /// The RTDE input variables this adapter writes (added to the servo input recipe).
    fn input_names(&self) -> Vec<&'static str>;
    /// Values for those inputs for a command (1 = open, 0 = closed; ≥ 0.5 opens).
    fn input_values(&self, command: f64) -> Vec<Value>;
    /// The opening (0 closed … 1 open) from the controller's digital outputs and inputs.
    fn opening(&self, digital_outputs: u64, digital_inputs: u64) -> f64;
}

/// A gripper on standard digital output `pin` (0–7): the output high closes it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct DigitalOutputGripper {
    pub pin: u8,
}

impl GripperAdapter for DigitalOutputGripper {
    fn input_names(&self) -> Vec<&'static str> {
        vec!["standard_digital_output_mask", "standard_digital_output"]
    }

    fn input_values(&self, command: f64) -> Vec<Value> {
        let bit = 1u8 << self.pin.min(7);
        let close = command < 0.5;
        vec![Value::Uint8(bit), Value::Uint8(if close { bit } else { 0 })]
    }

    fn opening(&self, digital_outputs: u64, _digital_inputs: u64) -> f64 {
        // No feedback wired: the commanded state is the best estimate.
        if digital_outputs >> self.pin.min(7) & 1 == 1 {
            0.0
        } else {
            1.0
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn digital_output_gripper_sets_only_its_pin() {
        let g = DigitalOutputGripper { pin: 3 };
        assert_eq!(g.input_values(0.0), vec![Value::Uint8(8), Value::Uint8(8)]);
        assert_eq!(g.input_values(1.0), vec![Value::Uint8(8), Value::Uint8(0)]);
        assert_eq!(g.opening(0b1000, 0), 0.0);
        assert_eq!(g.opening(0b0111, 0), 1.0);
    }
}
