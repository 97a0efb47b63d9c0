//! What workers report back to the app (carried by internal `Action`s).

use sadp_core::LabelSet;

/// The outcome of one control step (DESIGN.md §3), as shown in the rollout pane.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct StepReport {
    /// Step index of the recorded frame (0-based).
    pub(crate) step: u32,
    /// Subgoal active when the action was computed.
    pub(crate) subgoal: usize,
    /// Subgoal active after the switcher ran (None once the last one finished).
    pub(crate) next_subgoal: Option<usize>,
    pub(crate) p_t: Option<f32>,
    pub(crate) action: [f32; 8],
    pub(crate) latency_ms: f64,
    /// Clamps the robot applied to the commanded action.
    pub(crate) clamped: Vec<String>,
}

/// An episode opened for annotation.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct EpisodeOpened {
    pub(crate) id: String,
    pub(crate) task: String,
    pub(crate) labels: LabelSet,
    pub(crate) revision: String,
    pub(crate) review: String,
    /// Recorded p_t per frame (None where no policy scored the frame).
    pub(crate) scores: Vec<Option<f32>>,
}
