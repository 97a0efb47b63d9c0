//! Wiring from environment variables: the UR5e backend and the camera source `--robot ur5e`
//! takes its target points from. The driver and perception crates take typed configuration only.

pub(crate) mod perception;
pub(crate) mod ur5e;
