//! Episode files: round trip, schemas, damaged files.
#![allow(clippy::unwrap_used)]

mod common;

use sadp_sessions::{
    EpisodeError, EpisodeReader, EpisodeWriter, EventLevel, TOPIC_EVENTS, TOPIC_FRAME, TOPIC_RGB,
    TOPIC_TARGET_POINTS, TOPIC_TCP, WriterOptions,
};

#[test]
fn two_hundred_frames_with_512_points_round_trip_bit_exact() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("ep.mcap");
    let finished = common::write_episode(&path, 7, 200, 512);
    assert_eq!(finished.n_frames, 200);

    let reader = EpisodeReader::open(&path).unwrap();
    assert_eq!(reader.n_frames(), 200);
    assert!(!reader.is_interrupted());
    assert!(reader.recovery().is_none());
    let mut expected_meta = common::meta(7);
    expected_meta.success = Some(true);
    assert_eq!(
        reader.meta(),
        &expected_meta,
        "the last sadp.episode record wins"
    );

    let contents = reader.read().unwrap();
    assert_eq!(contents.steps.len(), 200);
    for (i, got) in contents.steps.iter().enumerate() {
        let want = common::step(7, i as u32, 512, i.is_multiple_of(10));
        // Bit-exact: compare the bit patterns, not approximate values.
        let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(
            got.frame.t.to_bits(),
            want.frame.t.to_bits(),
            "t of step {i}"
        );
        assert_eq!(bits(&got.frame.proprio), bits(&want.frame.proprio));
        assert_eq!(bits(&got.frame.action), bits(&want.frame.action));
        assert_eq!(
            got.frame.p_t.map(f32::to_bits),
            want.frame.p_t.map(f32::to_bits)
        );
        let flat = |p: &[[f32; 3]]| p.iter().flatten().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(
            flat(&got.target_points),
            flat(&want.target_points),
            "points of step {i}"
        );
        assert_eq!(
            got.tcp.to_array().map(f64::to_bits),
            want.tcp.to_array().map(f64::to_bits)
        );
        assert_eq!(got, &want, "step {i}");
    }
    assert_eq!(contents.events.len(), 4);
    assert_eq!(contents.events[1].text, "subgoal 1");
    assert_eq!(contents.events[1].level, EventLevel::Info);
    assert!((contents.events[1].t - 5.0).abs() < 1e-9);
}

#[test]
fn every_channel_names_its_schema() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("ep.mcap");
    common::write_episode(&path, 1, 20, 64);
    let reader = EpisodeReader::open(&path).unwrap();
    let mut channels: Vec<(String, String, Option<u64>)> = reader
        .channels()
        .iter()
        .map(|c| (c.topic.clone(), c.schema.clone(), c.messages))
        .collect();
    channels.sort();
    let want = |t: &str, s: &str, n: u64| (t.to_string(), s.to_string(), Some(n));
    assert_eq!(
        channels,
        vec![
            want(TOPIC_RGB, "foxglove.RawImage", 2),
            want(TOPIC_EVENTS, "foxglove.Log", 1),
            want(TOPIC_FRAME, "sadp.Frame", 20),
            want(TOPIC_TARGET_POINTS, "foxglove.PointCloud", 20),
            want(TOPIC_TCP, "foxglove.PoseInFrame", 20),
        ]
    );
}

#[test]
fn steps_out_of_order_and_nan_are_refused_without_writing() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("ep.mcap");
    let mut w = EpisodeWriter::create(&path, &common::meta(1)).unwrap();
    let err = w.write_step(&common::step(1, 1, 8, false)).unwrap_err();
    assert!(
        matches!(
            err,
            EpisodeError::StepOutOfOrder {
                expected: 0,
                got: 1,
                ..
            }
        ),
        "{err}"
    );
    let mut bad = common::step(1, 0, 8, false);
    bad.target_points[3][1] = f32::NAN;
    let err = w.write_step(&bad).unwrap_err().to_string();
    assert!(
        err.contains("target_points[3]") && err.contains("ep.mcap"),
        "{err}"
    );
    w.write_step(&common::step(1, 0, 8, false)).unwrap();
    assert_eq!(w.frames_written(), 1);
    w.finish(None).unwrap();
    let r = EpisodeReader::open(&path).unwrap();
    assert_eq!(r.n_frames(), 1);
    assert_eq!(r.meta().success, None);
    // Episode files are immutable: creating over one is refused.
    let err = EpisodeWriter::create(&path, &common::meta(1)).unwrap_err();
    assert!(matches!(err, EpisodeError::Exists { .. }), "{err}");
}

#[test]
fn truncated_file_names_the_problem_and_recovers_complete_chunks() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("ep.mcap");
    let options = WriterOptions {
        chunk_size: 64 * 1024,
        ..WriterOptions::default()
    };
    common::write_episode_with(&path, 3, 200, 512, options);
    let bytes = std::fs::read(&path).unwrap();
    let cut = dir.path().join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 2 / 3]).unwrap();

    let err = EpisodeReader::open(&cut).unwrap_err();
    let msg = err.to_string();
    assert!(matches!(err, EpisodeError::NoSummary { .. }), "{msg}");
    assert!(
        msg.contains("cut.mcap") && msg.contains("no summary"),
        "{msg}"
    );
    assert_eq!(msg.lines().count(), 1);

    let r = EpisodeReader::recover(&cut).unwrap();
    let report = r.recovery().unwrap().clone();
    assert!(report.frames > 50 && report.frames < 200, "{report:?}");
    assert!(report.stopped_because.contains("cut off"), "{report:?}");
    assert!(r.is_interrupted());
    let steps = r.read_steps().unwrap();
    assert_eq!(steps.len() as u64, report.frames);
    for (i, s) in steps.iter().enumerate() {
        assert_eq!(s, &common::step(3, i as u32, 512, i.is_multiple_of(10)));
    }
}

#[test]
fn corrupted_files_give_one_line_errors_naming_file_and_problem() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("ep.mcap");
    common::write_episode(&path, 4, 100, 512);
    let bytes = std::fs::read(&path).unwrap();

    let not_mcap = dir.path().join("notes.mcap");
    std::fs::write(&not_mcap, b"this is a text file, not an episode").unwrap();
    let msg = EpisodeReader::open(&not_mcap).unwrap_err().to_string();
    assert!(
        msg.contains("notes.mcap") && msg.contains("not an MCAP file"),
        "{msg}"
    );

    // Flip bytes in the middle of the data section: the summary still opens, decoding fails.
    let mut flipped = bytes.clone();
    let mid = bytes.len() / 3;
    for b in &mut flipped[mid..mid + 64] {
        *b ^= 0xA5;
    }
    let bad = dir.path().join("flipped.mcap");
    std::fs::write(&bad, &flipped).unwrap();
    let msg = EpisodeReader::open(&bad)
        .and_then(|r| r.read_steps().map(|_| ()))
        .unwrap_err()
        .to_string();
    assert!(
        msg.contains("flipped.mcap") && msg.contains("corrupt"),
        "{msg}"
    );
    assert_eq!(msg.lines().count(), 1, "{msg}");

    // Damage the summary section: the footer still points at it.
    let mut summary_damaged = bytes.clone();
    let n = bytes.len();
    for b in &mut summary_damaged[n - 400..n - 60] {
        *b = 0xFF;
    }
    let bad = dir.path().join("summary.mcap");
    std::fs::write(&bad, &summary_damaged).unwrap();
    let msg = EpisodeReader::open(&bad).unwrap_err().to_string();
    assert!(msg.contains("summary.mcap"), "{msg}");
    assert_eq!(msg.lines().count(), 1, "{msg}");

    let missing = dir.path().join("missing.mcap");
    let msg = EpisodeReader::open(&missing).unwrap_err().to_string();
    assert!(
        msg.contains("missing.mcap") && msg.contains("cannot open"),
        "{msg}"
    );
}

#[test]
fn recorder_memory_does_not_hold_the_episode() {
    // The writer streams chunks to disk: the file grows while steps are written.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("ep.mcap");
    let options = WriterOptions {
        chunk_size: 64 * 1024,
        ..WriterOptions::default()
    };
    let mut w = EpisodeWriter::create_with_options(&path, &common::meta(2), options).unwrap();
    let mut sizes = Vec::new();
    for i in 0..300 {
        w.write_step(&common::step(2, i, 512, false)).unwrap();
        if i % 100 == 99 {
            sizes.push(std::fs::metadata(&path).unwrap().len());
        }
    }
    // 100 steps of 512 points are ~600 kB: at least one 64 kB chunk each time must be on disk.
    assert!(
        sizes[0] > 300_000 && sizes[1] > sizes[0] + 300_000 && sizes[2] > sizes[1] + 300_000,
        "{sizes:?}"
    );
    w.finish(None).unwrap();
}

#[test]
fn durable_frames_count_synced_chunks_and_stay_zero_without_the_sync() {
    let dir = tempfile::tempdir().unwrap();
    for sync_chunks in [true, false] {
        let path = dir.path().join(format!("sync-{sync_chunks}.mcap"));
        let options = WriterOptions {
            chunk_size: 64 * 1024,
            sync_chunks,
            ..WriterOptions::default()
        };
        let mut w = EpisodeWriter::create_with_options(&path, &common::meta(4), options).unwrap();
        let mut durable = Vec::new();
        for i in 0..100 {
            w.write_step(&common::step(4, i, 512, false)).unwrap();
            durable.push(w.frames_durable());
        }
        if sync_chunks {
            // 100 steps of 512 points (~600 kB) close several 64 kB chunks: the count rises
            // at each, never past the steps written.
            assert!(durable.windows(2).all(|d| d[0] <= d[1]), "{durable:?}");
            assert!(
                durable
                    .iter()
                    .enumerate()
                    .all(|(i, &d)| d as usize <= i + 1)
            );
            assert!(durable[99] >= 80, "{durable:?}");
        } else {
            assert!(
                durable.iter().all(|&d| d == 0),
                "nothing is promised: {durable:?}"
            );
        }
        // Either way the chunks reach the file and the finished episode holds every step.
        let finished = w.finish(None).unwrap();
        assert_eq!(finished.n_frames, 100);
        assert_eq!(EpisodeReader::open(&path).unwrap().n_frames(), 100);
    }
}
