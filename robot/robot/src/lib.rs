//! `sadp-robot`: the interfaces every robot backend and sensor implements — [`Robot`],
//! [`camera::Camera`], [`TargetPointSource`], [`SuccessJudge`], [`DemoScene`] — the [`Limited`]
//! decorator, UR5e kinematics and the pinhole camera model. No I/O: the simulator (`sadp-sim`),
//! the UR5e driver (`sadp-ur5e`), the emulator (`sadp-ursim`) and perception (`sadp-perception`)
//! are crates of their own.

pub mod camera;
mod demo;
pub mod depth_model;
mod error;
mod judge;
pub mod kinematics;
mod limits;
mod proprio;
mod robot;
mod scene;
pub mod shape;
mod target;

pub use demo::DemoScene;
pub use error::RobotError;
pub use judge::SuccessJudge;
pub use limits::{Limited, Limits};
pub use proprio::{CONTROL_PERIOD, GripperFeedback, PROPRIO_CONTRACT, ProprioBuilder};
pub use robot::{ApplyReport, Recovery, Robot, RobotStatus, SceneSpec, StopHandle};
pub use scene::{ScenePart, SceneView};
pub use shape::Shape;
pub use target::TargetPointSource;
