//! `sadp-panes`: the ratatui panes of the SADP workstation. Each pane is a pure function of its
//! state (`fn render(state: &XState, area, buf)`): drawing reads state and never changes it, so
//! the TUI, headless snapshots and the snapshot tests all draw the same pixels.
//!
//! The states are plain data (strings and numbers) filled by the app from its backends; no pane
//! knows about robots, policies or the store.

pub mod annotation;
pub mod episodes;
pub mod event_log;
pub mod perception;
pub mod plan;
pub mod queue;
pub mod rollout;
mod score_chart;
pub mod screen;
pub mod status;
pub mod task;
pub mod teleop;
mod text;
pub mod timeline;

pub use screen::{Screen, ScreenState};
pub use text::buffer_to_text;
