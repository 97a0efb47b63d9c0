//! One recorded control step (`sadp.Frame` in the episode file, DESIGN.md §4.3).

use serde::{Deserialize, Serialize};

use crate::{ACTION_DIM, CoreError, PROPRIO_DIM};

/// Who produced the action of a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FrameSource {
    Policy,
    Teleop,
    Script,
}

impl FrameSource {
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Policy => "policy",
            Self::Teleop => "teleop",
            Self::Script => "script",
        }
    }
}

/// One control step: the state observed, the action applied, the active subgoal and, for policy
/// rollouts, the predicted continuation score `p_t`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Frame {
    pub step: u32,
    pub t: f64,
    pub proprio: Vec<f32>,
    pub action: [f32; ACTION_DIM],
    /// Index of the active subgoal in the plan.
    pub subgoal_index: u32,
    /// Predicted continuation score, when a policy with a continuation head produced the action.
    pub p_t: Option<f32>,
    pub source: FrameSource,
}

impl Frame {
    /// Checks lengths and finiteness; errors name the field.
    pub fn validate(&self) -> Result<(), CoreError> {
        if self.proprio.len() != PROPRIO_DIM {
            return Err(CoreError::field(
                "frame.proprio",
                format!("{} values", self.proprio.len()),
                format!("expected {PROPRIO_DIM}"),
            ));
        }
        if !self.t.is_finite() {
            return Err(CoreError::field("frame.t", self.t, "must be finite"));
        }
        let bad = |name: &str, v: &[f32]| {
            v.iter()
                .position(|x| !x.is_finite())
                .map(|i| CoreError::field(format!("frame.{name}[{i}]"), v[i], "must be finite"))
        };
        if let Some(e) = bad("proprio", &self.proprio).or_else(|| bad("action", &self.action)) {
            return Err(e);
        }
        if let Some(p) = self.p_t
            && !(0.0..=1.0).contains(&p)
        {
            return Err(CoreError::field("frame.p_t", p, "must be within [0, 1]"));
        }
        Ok(())
    }
}
