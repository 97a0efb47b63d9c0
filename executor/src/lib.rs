//! `sadp-executor`, the scripted executor (paper §III-A): a plan's primitives run in a
//! [`sadp_robot::DemoScene`] (the simulator) from privileged object poses, producing per-step
//! observations and actions and the subgoal segment ends — the labelled demonstrations
//! `sadp-tui generate` records.

mod motion;
mod run;

pub use run::{DemoStep, Demonstration, ExecutorConfig, SETTLE_STEPS, execute, execute_from};
