//! `sadp-sessions`: Episode files (MCAP), the SQLite store, label revisions, the retraining queue and training-set export.
//!
//! Not built yet: Built by issue 2 (foundation). This crate exports nothing until then.
