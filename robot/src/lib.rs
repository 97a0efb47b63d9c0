//! `sadp-robot`: The Robot trait and its backends: simulator, UR5e over RTDE, kinematics, teleop, perception.
//!
//! Not built yet: Built by issue 3 (simulator) and issue 7 (UR5e). This crate exports nothing until then.
