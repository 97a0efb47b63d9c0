//! Builds a store with two accepted, relabelled, queued episodes under `DIR/data`, exports it to
//! `DIR/export` with the deterministic test encoder, and writes `DIR/expected.json` (the
//! continuation labels and segment texts of each episode's latest revision, from the store), for
//! `tests/python/test_export_safetensors.py`.
//!
//! `cargo run -p sadp-sessions --example export_fixture -- DIR`
#![allow(clippy::unwrap_used)]

#[path = "../tests/common/mod.rs"]
mod common;

use sadp_core::HashTestEncoder;

fn main() {
    let Some(dir) = std::env::args_os().nth(1).map(std::path::PathBuf::from) else {
        eprintln!("usage: export_fixture DIR");
        std::process::exit(2);
    };
    let store = common::export_fixture::store_in(&dir);
    let ids = common::export_fixture::queued_store(&store, 2, 40, 700);
    let report = sadp_sessions::export_training_set(
        &store,
        &dir.join("export"),
        &HashTestEncoder::new(384),
        &mut |_| {},
    )
    .unwrap();
    let episodes: Vec<_> = ids
        .iter()
        .map(|id| {
            let rev = store.latest_labels(*id).unwrap().unwrap();
            serde_json::json!({
                "store_id": id.0,
                "label_revision": rev.id.0,
                "continuation": rev.labels.continuation(),
                "segments": rev.labels.segments().iter().map(|s| serde_json::json!({
                    "text": s.text, "first": s.first, "last": s.last
                })).collect::<Vec<_>>(),
            })
        })
        .collect();
    let expected = serde_json::json!({"episodes": episodes, "dataset": report.dataset});
    std::fs::write(
        dir.join("expected.json"),
        serde_json::to_string_pretty(&expected).unwrap(),
    )
    .unwrap();
}
