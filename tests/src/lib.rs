//! End-to-end tests live in `tests/tests/*.rs`; this library holds their shared helpers.
