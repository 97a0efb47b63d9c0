//! A recording process killed with SIGKILL mid-episode: the frames of its complete chunks are
//! recovered and the store lists the episode as interrupted.
//!
//! The parent re-runs this test binary as the child (`child_records_until_killed`, ignored in
//! normal runs). The child prints `step N` after each step; the parent reads those lines from
//! the pipe (no sleeping), kills the child once enough steps are written, then recovers.
#![allow(clippy::unwrap_used)]

mod common;

use std::io::{BufRead, BufReader, Write};
use std::path::PathBuf;
use std::process::{Command, Stdio};

use sadp_sessions::{
    EpisodeError, EpisodeReader, EpisodeStatus, EpisodeWriter, Store, WriterOptions,
};

const CHILD_ENV: &str = "SADP_SIGKILL_CHILD_FILE";
const SEED: u64 = 11;
const POINTS: usize = 512;

#[test]
#[ignore = "run only as the child of recording_killed_mid_episode_is_recovered"]
fn child_records_until_killed() {
    let Some(path) = std::env::var_os(CHILD_ENV) else {
        return;
    };
    let options = WriterOptions {
        chunk_size: 64 * 1024,
        ..WriterOptions::default()
    };
    let mut w =
        EpisodeWriter::create_with_options(&PathBuf::from(path), &common::meta(SEED), options)
            .unwrap();
    let mut out = std::io::stdout().lock();
    // Bounded so that a parent that never kills cannot leave a runaway process.
    for i in 0..200_000 {
        w.write_step(&common::step(SEED, i, POINTS, false)).unwrap();
        writeln!(out, "step {i}").unwrap();
        out.flush().unwrap();
    }
}

#[test]
fn recording_killed_mid_episode_is_recovered() {
    let dir = tempfile::tempdir().unwrap();
    let store = Store::open(dir.path()).unwrap();
    let path = store.episodes_dir().join("killed.mcap");
    let mut child = Command::new(std::env::current_exe().unwrap())
        .args([
            "--ignored",
            "--exact",
            "child_records_until_killed",
            "--nocapture",
            "--test-threads",
            "1",
        ])
        .env(CHILD_ENV, &path)
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let stdout = child.stdout.take().unwrap();
    let mut written = None;
    for line in BufReader::new(stdout).lines() {
        let line = line.unwrap();
        if let Some(n) = line.strip_prefix("step ") {
            let n: u32 = n.parse().unwrap();
            if n >= 300 {
                written = Some(n + 1);
                break;
            }
        }
    }
    let written = written.expect("the child stopped before writing 300 steps");
    child.kill().unwrap(); // SIGKILL on Unix
    let status = child.wait().unwrap();
    assert!(!status.success());

    let err = EpisodeReader::open(&path).unwrap_err();
    assert!(matches!(err, EpisodeError::NoSummary { .. }), "{err}");

    let reader = EpisodeReader::recover(&path).unwrap();
    let report = reader.recovery().unwrap().clone();
    // 300 steps of 512 points are ~1.8 MB: many 64 kB chunks are complete, the last may not be.
    assert!(report.frames >= 200, "{report:?}");
    assert!(report.frames <= u64::from(written) + 1, "{report:?}");
    assert!(report.complete_chunks >= 10, "{report:?}");
    assert_eq!(reader.meta().instruction, common::meta(SEED).instruction);
    assert_eq!(reader.meta().success, None);
    let steps = reader.read_steps().unwrap();
    assert_eq!(steps.len() as u64, report.frames);
    for (i, s) in steps.iter().enumerate() {
        assert_eq!(
            s,
            &common::step(SEED, i as u32, POINTS, false),
            "recovered step {i}"
        );
    }

    let listed = store.register_unlisted().unwrap();
    assert_eq!(listed.len(), 1);
    let record = listed[0].1.as_ref().unwrap();
    assert_eq!(record.status, EpisodeStatus::Interrupted);
    assert_eq!(u64::from(record.n_frames), report.frames);
    let all = store.episodes().unwrap();
    assert_eq!(all.len(), 1);
    assert_eq!(all[0].status, EpisodeStatus::Interrupted);
}
