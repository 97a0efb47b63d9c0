//! The LLM planner: one blocking chat-completions request per plan, with a timeout, bounded
//! retries with exponential backoff for transient failures, and strict validation of the answer.

use std::time::Duration;

use sadp_core::Plan;

use super::config::LlmConfig;
use super::prompt::request_body;
use super::response::plan_from_response;
use crate::planner::excerpt;
use crate::{PlanError, Planner};

/// Plans through any OpenAI-compatible chat-completions endpoint (OpenAI, Ollama, llama.cpp).
#[derive(Debug)]
pub struct LlmPlanner {
    config: LlmConfig,
    client: reqwest::blocking::Client,
}

impl LlmPlanner {
    /// Builds the HTTP client (rustls, the config's timeout).
    pub fn new(config: LlmConfig) -> Result<Self, PlanError> {
        let client = reqwest::blocking::Client::builder()
            .timeout(config.timeout)
            .connect_timeout(config.timeout.min(Duration::from_secs(10)))
            .user_agent(concat!("sadp-planner/", env!("CARGO_PKG_VERSION")))
            .build()
            .map_err(|e| PlanError::Config(format!("cannot build the HTTP client: {e}")))?;
        Ok(Self { config, client })
    }

    /// The configuration in use (its `Debug` redacts the key).
    pub fn config(&self) -> &LlmConfig {
        &self.config
    }

    /// Sends one chat-completions request with `body` and returns the response text, with the
    /// same retry policy as planning. Also used by the VLM success judge.
    pub fn complete(&self, body: &serde_json::Value) -> Result<String, PlanError> {
        let attempts = self.config.retries + 1;
        let mut wait = self.config.backoff;
        let mut attempt = 1;
        loop {
            match self.send_once(body) {
                Ok(text) => return Ok(text),
                Err(e) if e.is_transient() && attempt < attempts => {
                    std::thread::sleep(wait);
                    wait = wait.saturating_mul(2);
                    attempt += 1;
                }
                Err(e) if attempt > 1 => {
                    return Err(PlanError::RetriesExhausted {
                        attempts: attempt,
                        last: Box::new(e),
                    });
                }
                Err(e) => return Err(e),
            }
        }
    }

    fn send_once(&self, body: &serde_json::Value) -> Result<String, PlanError> {
        let url = self.config.endpoint();
        let mut request = self.client.post(&url).json(body);
        if let Some(key) = &self.config.api_key {
            request = request.bearer_auth(key);
        }
        let map_err = |e: reqwest::Error| {
            if e.is_timeout() {
                PlanError::Timeout {
                    url: url.clone(),
                    seconds: self.config.timeout.as_secs_f64(),
                }
            } else {
                PlanError::Transport {
                    url: url.clone(),
                    reason: root_cause(&e),
                }
            }
        };
        let response = request.send().map_err(map_err)?;
        let status = response.status();
        let text = response.text().map_err(map_err)?;
        if !status.is_success() {
            return Err(PlanError::Http {
                url,
                status: status.as_u16(),
                body: excerpt(&text, 200),
            });
        }
        Ok(text)
    }
}

impl Planner for LlmPlanner {
    fn name(&self) -> String {
        format!("llm {} @ {}", self.config.model, self.config.endpoint())
    }

    fn plan(&self, instruction: &str, scene_objects: &[String]) -> Result<Plan, PlanError> {
        if instruction.trim().is_empty() {
            return Err(PlanError::Unrecognised {
                instruction: String::new(),
                reason: "the instruction is empty".into(),
                understood: "any instruction over the scene's objects".into(),
            });
        }
        let body = request_body(&self.config.model, instruction, scene_objects);
        let text = self.complete(&body)?;
        plan_from_response(&self.config.endpoint(), &text, scene_objects)
    }
}

/// The innermost cause of a reqwest error (its Display hides the OS error).
fn root_cause(e: &(dyn std::error::Error + 'static)) -> String {
    let mut cause = e;
    while let Some(next) = cause.source() {
        cause = next;
    }
    if std::ptr::eq(cause as *const _ as *const u8, e as *const _ as *const u8) {
        e.to_string()
    } else {
        format!("{e}: {cause}")
    }
}
