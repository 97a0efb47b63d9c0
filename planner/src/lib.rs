//! `sadp-planner`: an instruction to a [`sadp_core::Plan`] (the built-in planner for the nine
//! task families, or an LLM over an OpenAI-compatible endpoint). Depends on `sadp-core` alone; the
//! scripted executor that turns a plan into demonstrations is `sadp-executor`.

mod builtin;
mod families;
mod llm;
mod planner;

pub use builtin::BuiltinPlanner;
pub use families::{OBJECT_NAMES, plan_for_task, task_objects};
pub use llm::{DEFAULT_MODEL, DEFAULT_URL, LlmConfig, LlmPlanner, MAX_RESPONSE_BYTES};
pub use planner::{PlanError, Planner, check_scene_objects};
