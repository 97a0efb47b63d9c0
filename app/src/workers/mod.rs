//! The workers: threads that own the slow or blocking parts of the workstation and talk to the
//! app over channels. The app sends commands; every worker answers with [`crate::report::Report`]s.
//!
//! - [`robot`]: the rollout (robot, policy, recorder, Rerun log), control steps on request;
//!   [`perception`]: its camera pipeline's commands (list clusters, pick targets).
//! - [`io`]: the file / store worker, on [`store`]'s operations.
//! - [`planner`]: one-shot planning jobs.
//! - [`gamepad`]: gamepad input.
//! - [`sink`]: the episode writer the recorder in the robot worker writes to.
//!
//! Dependencies point one way: `io → store`, `robot → sink`; no worker module imports another
//! otherwise, and none imports the app state.

pub(crate) mod gamepad;
pub(crate) mod io;
pub(crate) mod perception;
pub(crate) mod planner;
pub(crate) mod robot;
pub(crate) mod sink;
pub(crate) mod store;
