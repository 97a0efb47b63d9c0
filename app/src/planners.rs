//! The planners `--planner` names, and the one factory that builds them (the workstation and
//! `generate` both go through [`build`]).

use std::path::Path;
use std::sync::Arc;

use anyhow::{Context, Result};

use sadp_planner::{BuiltinPlanner, LlmConfig, LlmPlanner, Planner};

/// Which planner decomposes the instruction (`--planner`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub(crate) enum PlannerKind {
    /// The embedded rule-based planner (no network).
    Builtin,
    /// An OpenAI-compatible endpoint (SADP_LLM_URL, SADP_LLM_MODEL, OPENAI_API_KEY or the
    /// config file).
    Llm,
}

impl PlannerKind {
    /// The `--planner` value.
    pub(crate) fn name(self) -> &'static str {
        match self {
            Self::Builtin => "builtin",
            Self::Llm => "llm",
        }
    }
}

/// Builds the planner `kind`; the LLM planner reads `llm_config` [default: $SADP_CONFIG or
/// ~/.config/sadp/config.toml].
pub(crate) fn build(kind: PlannerKind, llm_config: Option<&Path>) -> Result<Arc<dyn Planner>> {
    Ok(match kind {
        PlannerKind::Builtin => Arc::new(BuiltinPlanner::new()),
        PlannerKind::Llm => {
            let file = llm_config
                .map(Path::to_path_buf)
                .or_else(LlmConfig::default_file);
            let config =
                LlmConfig::load(file.as_deref()).context("the LLM endpoint configuration")?;
            Arc::new(LlmPlanner::new(config)?)
        }
    })
}
