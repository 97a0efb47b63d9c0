//! `sadp-planner`: an instruction to a [`sadp_core::Plan`] (the built-in planner for the nine
//! task families, or an LLM over an OpenAI-compatible endpoint), and the scripted executor that
//! turns a plan into labelled demonstrations in the simulator (paper §III-A).

mod builtin;
mod executor;
mod families;
mod llm;
mod planner;

pub use builtin::BuiltinPlanner;
pub use executor::{DemoScene, DemoStep, Demonstration, ExecutorConfig, execute};
pub use families::{OBJECT_NAMES, plan_for_task, task_objects};
pub use llm::{DEFAULT_MODEL, DEFAULT_URL, LlmConfig, LlmPlanner};
pub use planner::{PlanError, Planner, check_scene_objects};
