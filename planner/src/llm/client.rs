//! The LLM planner: one blocking chat-completions request per plan, with an overall deadline
//! (connect to the last byte of the body), a capped response body, bounded retries with
//! exponential backoff for transient failures, and strict validation of the answer.

use std::io::Read;
use std::time::{Duration, Instant};

use sadp_core::Plan;

use super::config::{LlmConfig, key_may_go_to};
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
    /// Builds the HTTP client (rustls, the config's timeout). Refuses a key that would travel
    /// in the clear (see [`LlmConfig::check_key_transport`]); redirects are followed only where
    /// the key may go.
    pub fn new(config: LlmConfig) -> Result<Self, PlanError> {
        config.check_key_transport()?;
        let with_key = config.api_key.is_some();
        let redirects = reqwest::redirect::Policy::custom(move |attempt| {
            if attempt.previous().len() >= 5 {
                attempt.error("more than 5 redirects")
            } else if with_key && !key_may_go_to(attempt.url()) {
                attempt.error("redirect to a plain http:// host that is not loopback (the API key is sent only over https)")
            } else {
                attempt.follow()
            }
        });
        let client = reqwest::blocking::Client::builder()
            .timeout(config.timeout)
            .connect_timeout(config.timeout.min(Duration::from_secs(10)))
            .redirect(redirects)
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
        let deadline = Instant::now() + self.config.timeout;
        // The request's own timeout runs from connecting to the body's end (overall deadline).
        let mut request = self
            .client
            .post(&url)
            .timeout(self.config.timeout)
            .json(body);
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
        let text = self.read_body(response, &url, deadline)?;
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

impl LlmPlanner {
    /// Reads at most [`MAX_RESPONSE_BYTES`] of the body before `deadline`, never more: a body
    /// that claims or streams more is refused without being held in memory.
    fn read_body(
        &self,
        mut response: reqwest::blocking::Response,
        url: &str,
        deadline: Instant,
    ) -> Result<String, PlanError> {
        let timeout = || PlanError::Timeout {
            url: url.to_owned(),
            seconds: self.config.timeout.as_secs_f64(),
        };
        let too_large = |what: String| PlanError::BadResponse {
            url: url.to_owned(),
            reason: format!(
                "response body {what}, more than the {} MiB a chat completion may take",
                MAX_RESPONSE_BYTES >> 20
            ),
            excerpt: String::new(),
        };
        if let Some(n) = response
            .content_length()
            .filter(|n| *n > MAX_RESPONSE_BYTES as u64)
        {
            return Err(too_large(format!("announces {n} bytes")));
        }
        let mut body = Vec::new();
        let mut buf = vec![0u8; 64 * 1024];
        loop {
            if Instant::now() >= deadline {
                return Err(timeout());
            }
            let n = match response.read(&mut buf) {
                Ok(0) => break,
                Ok(n) => n,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
                Err(e)
                    if e.kind() == std::io::ErrorKind::TimedOut || Instant::now() >= deadline =>
                {
                    return Err(timeout());
                }
                Err(e) => {
                    return Err(PlanError::Transport {
                        url: url.to_owned(),
                        reason: format!("reading the response: {}", root_cause(&e)),
                    });
                }
            };
            if body.len() + n > MAX_RESPONSE_BYTES {
                return Err(too_large(format!("exceeds {MAX_RESPONSE_BYTES} bytes")));
            }
            body.extend_from_slice(&buf[..n]);
        }
        Ok(String::from_utf8_lossy(&body).into_owned())
    }
}

/// The most bytes of a response body read (a plan is a few KiB; the VLM judge's answers too).
pub const MAX_RESPONSE_BYTES: usize = 4 << 20;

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
