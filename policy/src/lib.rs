//! `sadp-policy`: SADP inference on ONNX Runtime: bundle, text encoder, DDIM, switcher.
//!
//! Not built yet: Built by issue 5. This crate exports nothing until then.
