//! The [`Planner`] contract: an instruction (and the objects of the scene) to a validated
//! [`Plan`]. Every backend returns either a plan that passed [`Plan::validate`] and names only
//! scene objects, or one [`PlanError`] that says what was wrong — never a partial plan.

use sadp_core::{CoreError, Plan};

/// Turns a task instruction into an ordered list of subgoals with primitives.
pub trait Planner: Send + Sync {
    /// Short name shown to the operator (`builtin`, `llm gpt-4o @ http://…`).
    fn name(&self) -> String;

    /// Decomposes `instruction` into a plan whose objects are among `scene_objects` (when the
    /// list is empty, the planner's own object vocabulary is used).
    fn plan(&self, instruction: &str, scene_objects: &[String]) -> Result<Plan, PlanError>;
}

/// Why no plan was produced. Messages quote the offending text and say what would be accepted.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PlanError {
    /// The built-in planner does not recognise the instruction.
    #[error(
        "cannot plan {instruction:?}: {reason}. The built-in planner understands: {understood}"
    )]
    Unrecognised {
        instruction: String,
        reason: String,
        understood: String,
    },
    /// The plan names an object that is not in the scene.
    #[error("plan {path}: object {object:?} is not in the scene (scene objects: {scene})")]
    UnknownObject {
        path: String,
        object: String,
        scene: String,
    },
    /// The planner is misconfigured (missing URL or model, unreadable config file, …).
    #[error("LLM planner configuration: {0}")]
    Config(String),
    /// The endpoint answered with an HTTP error status.
    #[error("LLM endpoint {url} answered HTTP {status}: {body}")]
    Http {
        url: String,
        status: u16,
        body: String,
    },
    /// No answer within the timeout.
    #[error("LLM endpoint {url} did not answer within {seconds:.1} s")]
    Timeout { url: String, seconds: f64 },
    /// The connection failed (refused, reset, TLS, …).
    #[error("LLM endpoint {url} unreachable: {reason}")]
    Transport { url: String, reason: String },
    /// The endpoint answered, but not with a chat completion carrying plan JSON.
    #[error("LLM endpoint {url} returned an unusable response: {reason}: {excerpt}")]
    BadResponse {
        url: String,
        reason: String,
        excerpt: String,
    },
    /// The model's plan JSON violates the plan schema (non-JSON, unknown primitive, …).
    #[error("LLM plan rejected: {source}; model output: {excerpt}")]
    InvalidPlan {
        #[source]
        source: CoreError,
        excerpt: String,
    },
    /// A transient failure persisted through every retry.
    #[error("{last} (gave up after {attempts} attempts)")]
    RetriesExhausted {
        attempts: u32,
        #[source]
        last: Box<PlanError>,
    },
}

impl PlanError {
    /// Whether retrying the same request may succeed (server errors, timeouts, dropped
    /// connections). Client errors and invalid plans are final.
    pub fn is_transient(&self) -> bool {
        match self {
            Self::Http { status, .. } => *status >= 500 || *status == 429,
            Self::Timeout { .. } | Self::Transport { .. } => true,
            _ => false,
        }
    }
}

/// Checks that every object of `plan` is among `scene_objects` (no check when the list is empty).
pub fn check_scene_objects(plan: &Plan, scene_objects: &[String]) -> Result<(), PlanError> {
    if scene_objects.is_empty() {
        return Ok(());
    }
    for (i, object) in plan.objects.iter().enumerate() {
        if !scene_objects.contains(object) {
            return Err(PlanError::UnknownObject {
                path: format!("objects[{i}]"),
                object: object.clone(),
                scene: scene_objects.join(", "),
            });
        }
    }
    Ok(())
}

/// At most `max` characters of `text` on one line, quoted, with an ellipsis when cut.
pub(crate) fn excerpt(text: &str, max: usize) -> String {
    let flat = text.split_whitespace().collect::<Vec<_>>().join(" ");
    if flat.chars().count() > max {
        format!("{:?}…", flat.chars().take(max).collect::<String>())
    } else {
        format!("{flat:?}")
    }
}
