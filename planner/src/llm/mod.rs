//! The LLM planner over an OpenAI-compatible chat-completions endpoint (paper §III-A: GPT-4o,
//! temperature 0, VoxPoser-style prompts).

mod client;
mod config;
mod prompt;
mod response;

pub use client::{LlmPlanner, MAX_RESPONSE_BYTES};
pub use config::{DEFAULT_MODEL, DEFAULT_URL, LlmConfig};
