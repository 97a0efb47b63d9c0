//! The `sadp-tui` binary's command line, as a user meets it first: `--version`, the subcommands
//! in `--help`, and a bad `--robot` or `--planner` value refused by clap with the accepted values
//! named and exit status 2; `SADP_SIM_POINTS` checked and recorded. (Also makes `cargo test --workspace` build `target/debug/sadp-tui`,
//! which the end-to-end tests then reuse.)
#![allow(clippy::unwrap_used)]

use std::process::Command;

const BIN: &str = env!("CARGO_BIN_EXE_sadp-tui");

#[test]
fn version_and_help_name_the_program_and_its_subcommands() {
    let out = Command::new(BIN).arg("--version").output().unwrap();
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    assert_eq!(
        text.trim(),
        format!("sadp-tui {}", env!("CARGO_PKG_VERSION"))
    );

    let out = Command::new(BIN).arg("--help").output().unwrap();
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    for sub in [
        "generate",
        "eval",
        "metrics",
        "export",
        "train",
        "calibrate",
    ] {
        assert!(text.contains(sub), "--help lacks {sub}: {text}");
    }
}

#[test]
fn a_bad_robot_or_planner_value_lists_the_accepted_ones() {
    for (flag, value, accepted) in [
        ("--robot", "ur10", ["sim", "ur5e"]),
        ("--planner", "gpt", ["builtin", "llm"]),
    ] {
        let out = Command::new(BIN)
            .args([flag, value, "--headless", "--script", "/nonexistent"])
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(2), "{flag} {value}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(&format!("'{value}'")), "{err}");
        for a in accepted {
            assert!(err.contains(a), "{flag}: {a} not listed in {err}");
        }
    }
}

/// `SADP_SIM_POINTS`: a bad value stops `generate` and `eval` with one line naming the allowed
/// values; `camera` generates a demonstration through the simulated camera and its episode file
/// records the points' source.
#[test]
fn the_simulators_points_source_is_chosen_checked_and_recorded() {
    let store = tempfile::tempdir().unwrap();
    let dir = store.path().to_str().unwrap();
    for cmd in [
        &[
            "generate",
            "--task",
            "put_rubbish_in_bin",
            "--episodes",
            "1",
        ][..],
        &["eval", "--task", "put_rubbish_in_bin", "--episodes", "1"][..],
    ] {
        let out = Command::new(BIN)
            .args(["--store", dir])
            .args(cmd)
            .env("SADP_SIM_POINTS", "kinect")
            .output()
            .unwrap();
        assert!(!out.status.success(), "{cmd:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(err.trim().lines().count(), 1, "{cmd:?}: {err}");
        assert!(
            err.contains("SADP_SIM_POINTS=\"kinect\": expected truth, camera or camera:ideal"),
            "{cmd:?}: {err}"
        );
    }
    let out = Command::new(BIN)
        .args(["--store", dir])
        .args([
            "generate",
            "--task",
            "put_rubbish_in_bin",
            "--episodes",
            "1",
        ])
        .env("SADP_SIM_POINTS", "camera")
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(text.contains("kept 1 / 1"), "{text}");
    let episodes: Vec<_> = std::fs::read_dir(store.path().join("episodes"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    assert_eq!(episodes.len(), 1, "{episodes:?}");
    // MCAP metadata records are not compressed: the key, the value's length (u32 LE) and the
    // value are in the file as is.
    let bytes = std::fs::read(&episodes[0]).unwrap();
    let entry = b"points_source\x06\x00\x00\x00camera";
    assert!(
        bytes.windows(entry.len()).any(|w| w == entry),
        "no points_source = camera in the episode's metadata"
    );
}
