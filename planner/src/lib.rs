//! `sadp-planner`: Instruction to Plan (LLM or built-in) and the scripted executor for demonstrations.
//!
//! Not built yet: Built by issue 4. This crate exports nothing until then.
