//! `sadp-panes`: ratatui panes, each a pure function of its state.
//!
//! Not built yet: Built by issue 8. This crate exports nothing until then.
