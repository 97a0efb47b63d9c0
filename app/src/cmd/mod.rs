//! One file per subcommand; each exposes `XArgs` (clap) and `run(&GlobalArgs, XArgs)`.

pub(crate) mod calibrate;
pub(crate) mod eval;
pub(crate) mod export;
pub(crate) mod generate;
pub(crate) mod metrics;
pub(crate) mod predict;
pub(crate) mod review;
pub(crate) mod train;
pub(crate) mod warm_start;
pub(crate) mod workstation;
