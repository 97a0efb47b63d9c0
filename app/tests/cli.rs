//! The `sadp-tui` binary's command line, as a user meets it first: `--version`, the subcommands
//! in `--help`, and a bad `--robot` or `--planner` value refused by clap with the accepted values
//! named and exit status 2. (Also makes `cargo test --workspace` build `target/debug/sadp-tui`,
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
