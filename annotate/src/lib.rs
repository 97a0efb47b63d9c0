//! `sadp-annotate`: Boundary edits with undo, label validation, continuation metrics, evaluation reports.
//!
//! Not built yet: Built by issue 9. This crate exports nothing until then.
