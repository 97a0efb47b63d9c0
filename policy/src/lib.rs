//! `sadp-policy`: SADP inference on ONNX Runtime (DESIGN.md §3, §4.6, §4.7).
//!
//! - [`OnnxTextEncoder`]: the frozen sentence encoder (`models/text-encoder/`), implements
//!   [`sadp_core::TextEncoder`] with an embedding cache.
//! - [`OnnxPolicy`]: a policy bundle (`policy.json`, `encoder.onnx`, `denoiser.onnx`, and in
//!   format 3 `film_step.onnx`) validated
//!   against the robot and the text encoder; [`Policy::step`] runs FPS → normalise → encoder →
//!   10 DDIM steps → un-normalise → [`compose_chunk`] (absolute or relative rows → absolute
//!   actions, the commanded step clamped to the bundle's [`ActionSpace`] limits).
//! - [`SubgoalSwitcher`]: predicted (p_t < tau), oracle and operator switching, with events.
//! - [`Ddim`], [`MinMax`], [`GaussianNoise`]: the pieces, public for tests and tools.

mod action_space;
mod binding;
mod bundle;
mod compose;
mod ddim;
mod error;
mod graphs;
mod manifest;
mod noise;
mod normaliser;
mod onnx_policy;
mod policy;
mod preprocess;
mod runtime;
mod switcher;
mod text_encoder;
mod variant;

pub use action_space::{ActionKind, ActionSpace, RELATIVE_ACTION_DIM};
pub use bundle::bundle_hash;
pub use compose::{FirstStep, compose_chunk};
pub use ddim::{Ddim, DdimConfig, alphas_cumprod, squaredcos_cap_v2_betas};
pub use error::PolicyError;
pub use manifest::{EncoderSpec, Manifest, ObservationSpec, Observes, RobotSpec, TrainedScenes};
pub use noise::GaussianNoise;
pub use normaliser::MinMax;
pub use onnx_policy::{LoadOptions, OnnxPolicy, RawInputs};
pub use policy::{Policy, PolicyInfo, PolicyOutput, StepTimings};
pub use runtime::{ORT_DYLIB_ENV, SessionOptions, environment, resolve_dylib, venv_dylib};
pub use switcher::{SubgoalSwitcher, SwitchEvent, SwitchMode, SwitchReason};
pub use text_encoder::OnnxTextEncoder;
pub use variant::{SubgoalInput, Variant};
