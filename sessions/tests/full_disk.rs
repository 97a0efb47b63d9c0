//! A disk that fills up while recording. The parent re-runs this test binary as the child under
//! a file-size limit (`ulimit -f`, with SIGXFSZ ignored, so a write past it fails with EFBIG as
//! on a full disk). The child records until a step fails and reports the error and how many
//! steps were synced; the parent checks the error is one line naming the file and that every
//! synced step is recovered.
#![allow(clippy::unwrap_used)]

mod common;

use std::io::Write;
use std::path::PathBuf;
use std::process::Command;

use sadp_sessions::{EpisodeReader, EpisodeWriter, WriterOptions};

const CHILD_ENV: &str = "SADP_FULL_DISK_CHILD_FILE";
const SEED: u64 = 5;
/// The file-size limit in `ulimit -f` blocks (512 bytes for dash, 1024 for bash): 200–400 kB.
const BLOCKS: u32 = 400;

#[test]
#[ignore = "run only as the child of a_full_disk_while_recording_fails_the_step_and_keeps_the_synced_chunks"]
fn child_records_until_the_disk_is_full() {
    let Some(path) = std::env::var_os(CHILD_ENV) else {
        return;
    };
    let options = WriterOptions {
        chunk_size: 32 * 1024,
        ..WriterOptions::default()
    };
    let mut w =
        EpisodeWriter::create_with_options(&PathBuf::from(path), &common::meta(SEED), options)
            .unwrap();
    let mut out = std::io::stdout().lock();
    for i in 0..100_000 {
        if let Err(e) = w.write_step(&common::step(SEED, i, 512, false)) {
            writeln!(out, "durable {}", w.frames_durable()).unwrap();
            writeln!(out, "failed at step {i}: {e}").unwrap();
            out.flush().unwrap();
            // Closing fails too (no room for the summary); the file keeps its synced chunks.
            let closed = w.finish(None);
            writeln!(out, "finish ok: {}", closed.is_ok()).unwrap();
            return;
        }
    }
    writeln!(out, "never failed").unwrap();
}

#[test]
fn a_full_disk_while_recording_fails_the_step_and_keeps_the_synced_chunks() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("full.mcap");
    let script = format!(
        "trap '' XFSZ; ulimit -f {BLOCKS} && exec \"$0\" --ignored --exact child_records_until_the_disk_is_full --nocapture --test-threads 1"
    );
    let out = Command::new("sh")
        .arg("-c")
        .arg(script)
        .arg(std::env::current_exe().unwrap())
        .env(CHILD_ENV, &path)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    let line = |prefix: &str| {
        stdout
            .lines()
            .find_map(|l| l.split_once(prefix).map(|(_, rest)| rest.to_owned()))
            .unwrap_or_else(|| panic!("no {prefix:?} line in {stdout}"))
    };
    let durable: u64 = line("durable ").parse().unwrap();
    let failure = line("failed at step ");
    assert!(
        failure.contains("full.mcap") && failure.contains("File too large"),
        "{failure}"
    );
    assert!(
        durable >= 10,
        "{durable} steps synced before the disk filled"
    );
    let size = std::fs::metadata(&path).unwrap().len();
    assert!(size <= u64::from(BLOCKS) * 1024, "{size} bytes");

    let reader = EpisodeReader::open_or_recover(&path).unwrap();
    assert!(reader.is_interrupted());
    let steps = reader.read_steps().unwrap();
    assert!(steps.len() as u64 >= durable, "{} < {durable}", steps.len());
    for (i, s) in steps.iter().enumerate() {
        assert_eq!(s, &common::step(SEED, i as u32, 512, false), "step {i}");
    }
}
