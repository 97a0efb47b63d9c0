//! Where the LLM planner finds its endpoint: `SADP_LLM_URL`, `SADP_LLM_MODEL`, `OPENAI_API_KEY`,
//! or the `[llm]` table of the config file (the environment wins). The key is never logged,
//! shown or written anywhere: [`LlmConfig`]'s `Debug` redacts it.

use std::fmt;
use std::path::{Path, PathBuf};
use std::time::Duration;

use serde::Deserialize;

use crate::PlanError;

/// OpenAI's endpoint, used when no URL is configured.
pub const DEFAULT_URL: &str = "https://api.openai.com/v1";
/// The paper's planner model.
pub const DEFAULT_MODEL: &str = "gpt-4o";

/// Settings of an OpenAI-compatible chat-completions endpoint.
#[derive(Clone)]
pub struct LlmConfig {
    /// Base URL (`…/v1`) or the full `…/chat/completions` URL.
    pub url: String,
    pub model: String,
    /// Bearer token; `None` for local servers (Ollama, llama.cpp).
    pub api_key: Option<String>,
    /// Whole-request timeout.
    pub timeout: Duration,
    /// Retries after the first attempt, for 5xx, 429, timeouts and dropped connections only.
    pub retries: u32,
    /// Wait before the first retry; doubled for each further one.
    pub backoff: Duration,
}

impl fmt::Debug for LlmConfig {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("LlmConfig")
            .field("url", &self.url)
            .field("model", &self.model)
            .field("api_key", &self.api_key.as_ref().map(|_| "<redacted>"))
            .field("timeout", &self.timeout)
            .field("retries", &self.retries)
            .field("backoff", &self.backoff)
            .finish()
    }
}

impl Default for LlmConfig {
    fn default() -> Self {
        Self {
            url: DEFAULT_URL.to_owned(),
            model: DEFAULT_MODEL.to_owned(),
            api_key: None,
            timeout: Duration::from_secs(60),
            retries: 2,
            backoff: Duration::from_millis(500),
        }
    }
}

/// The `[llm]` table of the config file.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct FileLlm {
    url: Option<String>,
    model: Option<String>,
    api_key: Option<String>,
    timeout_s: Option<f64>,
    retries: Option<u32>,
    backoff_ms: Option<u64>,
}

#[derive(Debug, Default, Deserialize)]
struct FileConfig {
    #[serde(default)]
    llm: FileLlm,
}

impl LlmConfig {
    /// The chat-completions URL: `url` itself if it ends in `/chat/completions`, else
    /// `url + "/chat/completions"`.
    pub fn endpoint(&self) -> String {
        let base = self.url.trim_end_matches('/');
        if base.ends_with("/chat/completions") {
            base.to_owned()
        } else {
            format!("{base}/chat/completions")
        }
    }

    /// The default config file: `$SADP_CONFIG`, else `$XDG_CONFIG_HOME/sadp/config.toml`, else
    /// `~/.config/sadp/config.toml`.
    pub fn default_file() -> Option<PathBuf> {
        let var = |k: &str| std::env::var_os(k).filter(|v| !v.is_empty());
        if let Some(p) = var("SADP_CONFIG") {
            return Some(PathBuf::from(p));
        }
        if let Some(x) = var("XDG_CONFIG_HOME") {
            return Some(PathBuf::from(x).join("sadp/config.toml"));
        }
        var("HOME").map(|h| PathBuf::from(h).join(".config/sadp/config.toml"))
    }

    /// Loads the config file (if `file` exists) and then the environment.
    pub fn load(file: Option<&Path>) -> Result<Self, PlanError> {
        let text = match file {
            Some(path) if path.exists() => Some((
                path.display().to_string(),
                std::fs::read_to_string(path).map_err(|e| {
                    PlanError::Config(format!("cannot read {}: {e}", path.display()))
                })?,
            )),
            _ => None,
        };
        Self::from_sources(text.as_ref().map(|(p, t)| (p.as_str(), t.as_str())), &|k| {
            std::env::var(k).ok().filter(|v| !v.is_empty())
        })
    }

    /// Builds a config from a config file's (path, text) and an environment lookup.
    pub fn from_sources(
        file: Option<(&str, &str)>,
        env: &dyn Fn(&str) -> Option<String>,
    ) -> Result<Self, PlanError> {
        let mut cfg = Self::default();
        if let Some((path, text)) = file {
            let parsed: FileConfig = toml::from_str(text)
                .map_err(|e| PlanError::Config(format!("{path}: {}", e.message())))?;
            let f = parsed.llm;
            if let Some(v) = f.url {
                cfg.url = v;
            }
            if let Some(v) = f.model {
                cfg.model = v;
            }
            cfg.api_key = f.api_key.filter(|k| !k.is_empty());
            if let Some(s) = f.timeout_s {
                if !(s.is_finite() && s > 0.0) {
                    return Err(PlanError::Config(format!(
                        "{path}: llm.timeout_s must be a positive number of seconds (got {s})"
                    )));
                }
                cfg.timeout = Duration::from_secs_f64(s);
            }
            if let Some(v) = f.retries {
                cfg.retries = v.min(10);
            }
            if let Some(v) = f.backoff_ms {
                cfg.backoff = Duration::from_millis(v);
            }
        }
        if let Some(v) = env("SADP_LLM_URL") {
            cfg.url = v;
        }
        if let Some(v) = env("SADP_LLM_MODEL") {
            cfg.model = v;
        }
        if let Some(v) = env("OPENAI_API_KEY") {
            cfg.api_key = Some(v);
        }
        if !(cfg.url.starts_with("http://") || cfg.url.starts_with("https://")) {
            return Err(PlanError::Config(format!(
                "SADP_LLM_URL / llm.url must start with http:// or https:// (got {:?})",
                cfg.url
            )));
        }
        if cfg.model.trim().is_empty() {
            return Err(PlanError::Config(
                "SADP_LLM_MODEL / llm.model must not be empty".into(),
            ));
        }
        cfg.check_key_transport()?;
        Ok(cfg)
    }

    /// The API key is sent only over `https://` or to a loopback address (`localhost`,
    /// `127.0.0.0/8`, `::1`): a key with a plain `http://` URL to another host is refused.
    pub fn check_key_transport(&self) -> Result<(), PlanError> {
        if self.api_key.is_none() {
            return Ok(());
        }
        match reqwest::Url::parse(&self.url) {
            Ok(url) if key_may_go_to(&url) => Ok(()),
            Ok(url) => Err(PlanError::Config(format!(
                "refusing to send OPENAI_API_KEY / llm.api_key in the clear to {}: use an https:// URL, a loopback address, or unset the key (SADP_LLM_URL / llm.url = {:?})",
                url.host_str().unwrap_or("?"),
                self.url
            ))),
            Err(e) => Err(PlanError::Config(format!(
                "SADP_LLM_URL / llm.url {:?} is not a URL: {e}",
                self.url
            ))),
        }
    }
}

/// Whether a bearer key may be sent to `url`: https, or plain http to a loopback host.
pub(crate) fn key_may_go_to(url: &reqwest::Url) -> bool {
    let Some(host) = url.host_str() else {
        return false;
    };
    let host = host.trim_start_matches('[').trim_end_matches(']');
    match url.scheme() {
        "https" => true,
        "http" => {
            host.eq_ignore_ascii_case("localhost")
                || host
                    .parse::<std::net::IpAddr>()
                    .is_ok_and(|ip| ip.is_loopback())
        }
        _ => false,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn env<'a>(pairs: &'a [(&'a str, &'a str)]) -> impl Fn(&str) -> Option<String> + 'a {
        move |k| {
            pairs
                .iter()
                .find(|(n, _)| *n == k)
                .map(|(_, v)| (*v).to_owned())
        }
    }

    #[test]
    fn environment_overrides_the_file_and_the_key_is_redacted() {
        let file =
            "[llm]\nurl = \"http://localhost:11434/v1\"\nmodel = \"llama3\"\ntimeout_s = 5\n";
        let cfg = LlmConfig::from_sources(
            Some(("cfg.toml", file)),
            &env(&[
                ("SADP_LLM_MODEL", "qwen2.5"),
                ("OPENAI_API_KEY", "sk-secret-123"),
            ]),
        )
        .unwrap();
        assert_eq!(cfg.endpoint(), "http://localhost:11434/v1/chat/completions");
        assert_eq!(cfg.model, "qwen2.5");
        assert_eq!(cfg.timeout, Duration::from_secs(5));
        assert_eq!(cfg.api_key.as_deref(), Some("sk-secret-123"));
        let shown = format!("{cfg:?}");
        assert!(!shown.contains("sk-secret"), "{shown}");
        assert!(shown.contains("<redacted>"), "{shown}");
    }

    #[test]
    fn the_api_key_goes_only_over_https_or_to_a_loopback_address() {
        let with_key = |url: &str| {
            LlmConfig::from_sources(
                None,
                &env(&[("SADP_LLM_URL", url), ("OPENAI_API_KEY", "sk-secret-123")]),
            )
        };
        for ok in [
            "https://api.openai.com/v1",
            "https://10.0.0.5:8443/v1",
            "http://localhost:11434/v1",
            "http://127.0.0.1:8080/v1",
            "http://127.3.2.1/v1",
            "http://[::1]:8080/v1",
        ] {
            assert!(with_key(ok).is_ok(), "{ok}: {:?}", with_key(ok).err());
        }
        for bad in [
            "http://10.0.0.5:8080/v1",
            "http://llm.lab.example/v1",
            "http://localhost.example.com/v1",
            "http://[fe80::1]/v1",
        ] {
            let err = with_key(bad).unwrap_err().to_string();
            assert!(
                err.contains("in the clear") && err.contains("https://") && !err.contains("sk-"),
                "{bad}: {err}"
            );
            assert_eq!(err.lines().count(), 1, "{err}");
            // Without a key the same URL is fine (a local model server on the lab network).
            let cfg = LlmConfig::from_sources(None, &env(&[("SADP_LLM_URL", bad)]));
            assert!(cfg.is_ok(), "{bad}: {:?}", cfg.err());
        }
        // A config built by hand is checked by the planner too.
        let cfg = LlmConfig {
            url: "http://10.0.0.5/v1".into(),
            api_key: Some("sk-secret-123".into()),
            ..LlmConfig::default()
        };
        let err = crate::LlmPlanner::new(cfg).unwrap_err().to_string();
        assert!(err.contains("in the clear"), "{err}");
    }

    #[test]
    fn defaults_and_bad_values() {
        let cfg = LlmConfig::from_sources(None, &env(&[])).unwrap();
        assert_eq!(cfg.endpoint(), "https://api.openai.com/v1/chat/completions");
        assert_eq!(cfg.model, "gpt-4o");
        let full = LlmConfig::from_sources(
            None,
            &env(&[("SADP_LLM_URL", "http://h:8080/v1/chat/completions/")]),
        )
        .unwrap();
        assert_eq!(full.endpoint(), "http://h:8080/v1/chat/completions");
        let err = LlmConfig::from_sources(None, &env(&[("SADP_LLM_URL", "localhost:8080")]))
            .unwrap_err()
            .to_string();
        assert!(err.contains("\"localhost:8080\""), "{err}");
        let err = LlmConfig::from_sources(Some(("c.toml", "[llm]\nurll = 1\n")), &env(&[]))
            .unwrap_err()
            .to_string();
        assert!(err.contains("c.toml") && err.contains("urll"), "{err}");
        let err = LlmConfig::from_sources(Some(("c.toml", "[llm]\ntimeout_s = -1\n")), &env(&[]))
            .unwrap_err()
            .to_string();
        assert!(err.contains("timeout_s"), "{err}");
    }
}
