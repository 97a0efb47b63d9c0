//! A recording process killed with SIGKILL mid-episode: the frames of its complete chunks are
//! recovered and the store lists the episode as interrupted.
//!
//! The parent re-runs this test binary as the child (`child_records_until_killed`, ignored in
//! normal runs). The child prints `step N` after each step and, after step `PAUSE_AT`, `paused`,
//! then blocks on its stdin with the episode still open (no summary written): the parent kills it
//! there, so exactly `PAUSE_AT + 1` steps were handed to the writer however loaded the machine is
//! (no sleeping, no race between the last printed step and the kill).
#![allow(clippy::unwrap_used)]

mod common;

use std::io::{BufRead, BufReader, Write};
use std::path::PathBuf;
use std::process::{Command, Stdio};

use sadp_sessions::{
    EpisodeError, EpisodeReader, EpisodeStatus, EpisodeWriter, Registered, Store, WriterOptions,
};

const CHILD_ENV: &str = "SADP_SIGKILL_CHILD_FILE";
const SEED: u64 = 11;
const POINTS: usize = 512;
/// The child stops writing after this step and waits to be killed.
const PAUSE_AT: u32 = 300;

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
    for i in 0..=PAUSE_AT {
        w.write_step(&common::step(SEED, i, POINTS, false)).unwrap();
        writeln!(out, "step {i}").unwrap();
        out.flush().unwrap();
    }
    writeln!(out, "durable {}", w.frames_durable()).unwrap();
    writeln!(out, "paused").unwrap();
    out.flush().unwrap();
    // Blocks until the parent kills us; a parent that dies closes the pipe (EOF), and then the
    // child exits without finishing the episode, so no runaway process is left either way.
    let mut line = String::new();
    let _ = std::io::stdin().read_line(&mut line);
    std::process::exit(1);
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
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let stdout = child.stdout.take().unwrap();
    let mut last_step = None;
    let mut paused = false;
    let mut durable = 0u64;
    for line in BufReader::new(stdout).lines() {
        let line = line.unwrap();
        if let Some(n) = line.strip_prefix("step ") {
            last_step = Some(n.parse::<u32>().unwrap());
        } else if let Some(n) = line.strip_prefix("durable ") {
            durable = n.parse().unwrap();
        } else if line == "paused" {
            paused = true;
            break;
        }
    }
    assert!(
        paused,
        "the child stopped before pausing (last step {last_step:?})"
    );
    assert_eq!(last_step, Some(PAUSE_AT));
    let written = PAUSE_AT + 1;
    child.kill().unwrap(); // SIGKILL on Unix, while the child waits with the episode open
    let status = child.wait().unwrap();
    assert!(!status.success());

    let err = EpisodeReader::open(&path).unwrap_err();
    assert!(matches!(err, EpisodeError::NoSummary { .. }), "{err}");

    let reader = EpisodeReader::recover(&path).unwrap();
    let report = reader.recovery().unwrap().clone();
    // 300 steps of 512 points are ~1.8 MB: many 64 kB chunks are complete, the last may not be.
    assert!(report.frames >= 200, "{report:?}");
    // Every frame of a synced chunk survives the kill: only the chunk in flight is lost.
    assert!(
        report.frames >= durable && durable >= 200,
        "{report:?}, {durable} durable"
    );
    assert!(report.skipped.is_empty(), "{report:?}");
    // Only complete chunks are recovered, so never more than the child wrote.
    assert!(report.frames <= u64::from(written), "{report:?}");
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
    let Ok(Registered::Episode(record)) = &listed[0].1 else {
        panic!("{:?}", listed[0].1);
    };
    assert_eq!(record.status, EpisodeStatus::Interrupted);
    assert_eq!(u64::from(record.n_frames), report.frames);
    let all = store.episodes().unwrap();
    assert_eq!(all.len(), 1);
    assert_eq!(all[0].status, EpisodeStatus::Interrupted);
}
