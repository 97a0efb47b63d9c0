//! Safety on the workstation's side: the gate every command passes (robot_mode RUNNING, safety
//! NORMAL, program running) and the workspace and speed limits applied to targets.

/// The controller state the gate looks at.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ArmState {
    /// Controller time (s).
    pub timestamp: f64,
    pub q: [f64; 6],
    pub qd: [f64; 6],
    /// `[x, y, z, rx, ry, rz]`.
    pub tcp: [f64; 6],
    pub robot_mode: i32,
    pub safety_mode: i32,
    pub runtime_state: u32,
    pub robot_status_bits: u32,
    pub safety_status_bits: u32,
    pub digital_outputs: u64,
    pub digital_inputs: u64,
    /// Program handshake: last sequence number seen and status.
    pub ack: i32,
    pub program_status: i32,
}

/// Why the gate is closed, as one line for the operator; `None` when commands may be sent.
pub fn gate(s: &ArmState) -> Option<String> {
    match s.safety_mode {
        1 => {}
        3 => {
            return Some(
                "protective stop (safety_mode PROTECTIVE_STOP): inspect the cause, then recover \
                 (unlock after the controller's delay)"
                    .into(),
            );
        }
        5 => return Some("safeguard stop (safety_mode SAFEGUARD_STOP)".into()),
        6 | 7 => {
            return Some("emergency stop engaged: release the e-stop button, then recover".into());
        }
        m => return Some(format!("safety_mode {m} is not NORMAL")),
    }
    if s.robot_mode != 7 {
        return Some(format!(
            "robot_mode {} is not RUNNING (power on and release the brakes)",
            s.robot_mode
        ));
    }
    if s.robot_status_bits & 0b10 == 0 || s.runtime_state != 2 {
        return Some(format!(
            "control program not running (runtime_state {})",
            s.runtime_state
        ));
    }
    None
}

/// An axis-aligned workspace box for the TCP, in the base frame (metres).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Workspace {
    pub min: [f64; 3],
    pub max: [f64; 3],
}

impl Default for Workspace {
    /// The UR5e's reach in front of and around the base, above the table (z ≥ 0).
    fn default() -> Self {
        Self {
            min: [-0.85, -0.85, 0.0],
            max: [0.85, 0.85, 1.0],
        }
    }
}

impl Workspace {
    /// Clamps a position into the box; returns a note per clamped axis.
    pub fn clamp(&self, p: &mut [f64; 3]) -> Vec<String> {
        let mut notes = Vec::new();
        for (i, axis) in ["x", "y", "z"].iter().enumerate() {
            let c = p[i].clamp(self.min[i], self.max[i]);
            if c != p[i] {
                notes.push(format!(
                    "target {axis} {:.4} m clamped to the workspace [{:.3}, {:.3}]",
                    p[i], self.min[i], self.max[i]
                ));
                p[i] = c;
            }
        }
        notes
    }
}

/// Moves `from` towards `to` by at most `max_step` (Euclidean).
pub(crate) fn step_towards(from: [f64; 3], to: [f64; 3], max_step: f64) -> [f64; 3] {
    let d: [f64; 3] = std::array::from_fn(|i| to[i] - from[i]);
    let n = d.iter().map(|v| v * v).sum::<f64>().sqrt();
    if n <= max_step || n == 0.0 {
        to
    } else {
        std::array::from_fn(|i| from[i] + d[i] * max_step / n)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn running() -> ArmState {
        ArmState {
            robot_mode: 7,
            safety_mode: 1,
            runtime_state: 2,
            robot_status_bits: 3,
            ..ArmState::default()
        }
    }

    #[test]
    fn gate_names_each_cause() {
        assert_eq!(gate(&running()), None);
        let mut s = running();
        s.safety_mode = 3;
        assert!(gate(&s).unwrap().contains("protective stop"));
        s.safety_mode = 7;
        assert!(gate(&s).unwrap().contains("emergency stop"));
        let mut s = running();
        s.robot_mode = 3;
        assert!(gate(&s).unwrap().contains("robot_mode 3"));
        let mut s = running();
        s.runtime_state = 1;
        assert!(gate(&s).unwrap().contains("program not running"));
    }

    #[test]
    fn workspace_clamps_and_reports() {
        let w = Workspace::default();
        let mut p = [0.2, 0.1, -0.3];
        let notes = w.clamp(&mut p);
        assert_eq!(p, [0.2, 0.1, 0.0]);
        assert_eq!(notes.len(), 1);
        assert!(notes[0].contains("target z"));
        assert_eq!(
            step_towards([0.0; 3], [1.0, 0.0, 0.0], 0.25),
            [0.25, 0.0, 0.0]
        );
    }
}
