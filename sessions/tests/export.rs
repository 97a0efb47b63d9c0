//! Training-set export: shapes, dtypes, indexing contract, continuation labels, queue moves.
#![allow(clippy::unwrap_used)]

mod common;

use common::export_fixture::{queued_store, store_in};
use sadp_core::{HashTestEncoder, TextEncoder, farthest_point_sample};
use sadp_sessions::{
    EpisodeReader, ExportError, Manifest, QueueState, ReviewState, export_training_set,
};
use safetensors::{Dtype, SafeTensors};

fn i64s(t: &safetensors::tensor::TensorView<'_>) -> Vec<i64> {
    t.data()
        .chunks_exact(8)
        .map(|c| i64::from_le_bytes(c.try_into().unwrap()))
        .collect()
}

fn f32s(t: &safetensors::tensor::TensorView<'_>) -> Vec<f32> {
    t.data()
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes(c.try_into().unwrap()))
        .collect()
}

#[test]
fn two_queued_episodes_export_with_the_contract_shapes_and_labels() {
    let dir = tempfile::tempdir().unwrap();
    let store = store_in(dir.path());
    let ids = queued_store(&store, 2, 40, 700);
    let encoder = HashTestEncoder::new(384);
    let mut ticks = Vec::new();
    let out = dir.path().join("export");
    let report = export_training_set(&store, &out, &encoder, &mut |p| ticks.push(p)).unwrap();
    assert_eq!(ticks.len(), 2);
    assert_eq!(ticks[1].frames_done, 80);

    let bytes = std::fs::read(&report.dataset).unwrap();
    let st = SafeTensors::deserialize(&bytes).unwrap();
    let n = 80usize;
    let texts = &report.manifest.texts;
    for (name, dtype, shape) in [
        ("points", Dtype::F32, vec![n, 512, 3]),
        ("proprio", Dtype::F32, vec![n, 20]),
        ("action", Dtype::F32, vec![n, 8]),
        ("continuation", Dtype::U8, vec![n]),
        ("episode", Dtype::I64, vec![n]),
        ("frame", Dtype::I64, vec![n]),
        ("task_id", Dtype::I64, vec![n]),
        ("subgoal_id", Dtype::I64, vec![n]),
        ("subgoal_pos", Dtype::I64, vec![n]),
        ("text_emb", Dtype::F32, vec![texts.len(), 384]),
        ("source", Dtype::U8, vec![n]),
    ] {
        let t = st.tensor(name).unwrap();
        assert_eq!(t.dtype(), dtype, "{name}");
        assert_eq!(t.shape(), shape.as_slice(), "{name}");
    }

    // The manifest on disk is the one reported, and names the dataset's hash.
    let manifest: Manifest =
        serde_json::from_str(&std::fs::read_to_string(&report.manifest_path).unwrap()).unwrap();
    assert_eq!(manifest, report.manifest);
    assert_eq!(
        manifest.dataset_sha256,
        sadp_sessions::sha256_file(&report.dataset).unwrap()
    );
    assert_eq!(manifest.text_encoder.id, HashTestEncoder::ID);
    assert_eq!(manifest.text_encoder.dim, 384);
    assert_eq!(texts.len(), 5, "{texts:?}");
    assert_eq!(texts[0], "put the rubbish in the bin");

    let continuation = st.tensor("continuation").unwrap().data().to_vec();
    let episode = i64s(&st.tensor("episode").unwrap());
    let frame = i64s(&st.tensor("frame").unwrap());
    let task_id = i64s(&st.tensor("task_id").unwrap());
    let subgoal_id = i64s(&st.tensor("subgoal_id").unwrap());
    let subgoal_pos = i64s(&st.tensor("subgoal_pos").unwrap());
    let points = f32s(&st.tensor("points").unwrap());
    let proprio = f32s(&st.tensor("proprio").unwrap());
    let emb = f32s(&st.tensor("text_emb").unwrap());
    let source = st.tensor("source").unwrap().data().to_vec();

    for (k, id) in ids.iter().enumerate() {
        let m = &manifest.episodes[k];
        assert_eq!(m.store_id, id.0);
        // The scene it was recorded on: the task and the episode's scene seed.
        let record = store.episode(*id).unwrap();
        assert_eq!(
            (m.task.as_str(), m.seed),
            (record.meta.scene.as_str(), Some(record.meta.seed))
        );
        let latest = store.latest_labels(*id).unwrap().unwrap();
        assert_eq!(latest.revision, 2);
        assert_eq!(m.label_revision, latest.id.0);
        let rows = m.first_row as usize..=m.last_row as usize;
        // The fixture's frames cycle policy, teleop, script: 14 + 13 + 13 of 40, a correction.
        let counts: Vec<(&str, u32)> = m
            .frames_by_source
            .iter()
            .map(|(k, &v)| (k.as_str(), v))
            .collect();
        assert_eq!(counts, [("policy", 14), ("script", 13), ("teleop", 13)]);
        assert!(m.corrected());
        // Continuation labels are those of the latest revision.
        assert_eq!(
            &continuation[rows.clone()],
            latest.labels.continuation().as_slice()
        );
        let steps = EpisodeReader::open(&store.episode(*id).unwrap().path)
            .unwrap()
            .read_steps()
            .unwrap();
        for (i, row) in rows.enumerate() {
            assert_eq!(episode[row], k as i64);
            assert_eq!(frame[row], i as i64);
            assert_eq!(texts[task_id[row] as usize], m.instruction);
            let seg = latest.labels.segment_of(i as u32).unwrap();
            assert_eq!(subgoal_pos[row], seg as i64);
            assert_eq!(
                texts[subgoal_id[row] as usize],
                latest.labels.segments()[seg].text
            );
            assert_eq!(
                &proprio[row * 20..row * 20 + 20],
                steps[i].frame.proprio.as_slice()
            );
            // Who drove the frame: 0 policy, 1 teleop, 2 script.
            let code = match steps[i].frame.source {
                sadp_core::FrameSource::Policy => 0,
                sadp_core::FrameSource::Teleop => 1,
                sadp_core::FrameSource::Script => 2,
            };
            assert_eq!(source[row], code, "row {row}");
            let sampled: Vec<f32> = farthest_point_sample(&steps[i].target_points, 512)
                .unwrap()
                .into_iter()
                .flatten()
                .collect();
            assert_eq!(&points[row * 1536..(row + 1) * 1536], sampled.as_slice());
        }
    }
    let want = encoder
        .encode(&texts.iter().map(String::as_str).collect::<Vec<_>>())
        .unwrap();
    assert_eq!(emb, want.concat());

    // The entries moved to exported, linked to the export.
    let exported = store.queue_entries(Some(QueueState::Exported)).unwrap();
    assert_eq!(exported.len(), 2);
    assert!(exported.iter().all(|e| e.export == Some(report.export)));
    assert_eq!(store.export_entries(report.export).unwrap().len(), 2);
    assert_eq!(
        store.exports().unwrap()[0].dataset_sha256,
        manifest.dataset_sha256
    );

    // Nothing left to export; the same folder is never overwritten.
    assert!(matches!(
        export_training_set(&store, &out, &encoder, &mut |_| {}),
        Err(ExportError::NothingQueued)
    ));
}

#[test]
fn a_queued_episode_rejected_later_blocks_the_export_and_nothing_changes() {
    let dir = tempfile::tempdir().unwrap();
    let store = store_in(dir.path());
    let ids = queued_store(&store, 2, 20, 64);
    store
        .set_review(ids[1], ReviewState::Rejected, "bob", "bad grasp")
        .unwrap();
    let out = dir.path().join("export");
    let err =
        export_training_set(&store, &out, &HashTestEncoder::new(16), &mut |_| {}).unwrap_err();
    let msg = err.to_string();
    assert!(
        msg.contains("episode 2") && msg.contains("rejected"),
        "{msg}"
    );
    assert_eq!(
        store.queue_entries(Some(QueueState::Queued)).unwrap().len(),
        2
    );
    assert!(store.exports().unwrap().is_empty());
    assert!(!out.join("dataset.safetensors").exists());
}

#[test]
fn an_episode_file_changed_after_registration_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let store = store_in(dir.path());
    let ids = queued_store(&store, 1, 20, 64);
    let path = store.episode(ids[0]).unwrap().path;
    let mut bytes = std::fs::read(&path).unwrap();
    bytes.push(0);
    std::fs::write(&path, bytes).unwrap();
    let out = dir.path().join("export");
    let msg = export_training_set(&store, &out, &HashTestEncoder::new(16), &mut |_| {})
        .unwrap_err()
        .to_string();
    assert!(msg.contains("changed since it was registered"), "{msg}");
    assert!(!out.join("dataset.safetensors").exists());
    assert!(!out.join("dataset.safetensors.partial").exists());
    assert_eq!(
        store.queue_entries(Some(QueueState::Queued)).unwrap().len(),
        1
    );
}

#[test]
fn a_frame_without_target_points_fails_the_export_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    let store = store_in(dir.path());
    queued_store(&store, 1, 20, 0);
    let out = dir.path().join("export");
    let msg = export_training_set(&store, &out, &HashTestEncoder::new(16), &mut |_| {})
        .unwrap_err()
        .to_string();
    assert!(
        msg.contains("frame 0") && msg.contains("point cloud is empty"),
        "{msg}"
    );
    assert!(!out.join("dataset.safetensors").exists());
    assert_eq!(
        store.queue_entries(Some(QueueState::Queued)).unwrap().len(),
        1
    );
}
