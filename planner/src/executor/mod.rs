//! The scripted executor: a plan's primitives run in a simulated scene from privileged object
//! poses, producing per-step observations and actions and the subgoal segment ends.

mod motion;
mod run;
mod scene;

pub use run::{DemoStep, Demonstration, ExecutorConfig, execute};
pub use scene::DemoScene;
