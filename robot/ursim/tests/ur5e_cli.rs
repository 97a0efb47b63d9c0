//! The `sadp-ursim` binary: help, one-line errors, start-up line, and the fault control channel.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test helpers panic on failure

use std::io::{BufRead, BufReader, Write};
use std::net::TcpStream;
use std::process::{Command, Stdio};

const BIN: &str = env!("CARGO_BIN_EXE_sadp-ursim");

#[test]
fn help_and_bad_arguments() {
    let out = Command::new(BIN).arg("--help").output().unwrap();
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("--port-base") && text.contains("protective_stop"),
        "{text}"
    );
    let out = Command::new(BIN)
        .args(["--port-base", "seventy"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.contains("\"seventy\""), "{err}");
    // A speed outside 1..=MAX_SPEED, or not a number, is one line naming it.
    for (bad, env) in [("0", false), ("abc", false), ("21", false), ("0.5", true)] {
        let mut cmd = Command::new(BIN);
        if env {
            cmd.env("SADP_URSIM_SPEED", bad);
        } else {
            cmd.args(["--speed", bad]);
        }
        let out = cmd.output().unwrap();
        assert_eq!(out.status.code(), Some(2), "--speed {bad}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(err.lines().count(), 1, "{err}");
        assert!(err.contains(&format!("{bad:?} is not a speed")), "{err}");
    }
}

#[test]
fn version_and_environment_variables() {
    let out = Command::new(BIN).arg("--version").output().unwrap();
    assert!(out.status.success());
    assert_eq!(
        String::from_utf8_lossy(&out.stdout).trim(),
        format!("sadp-ursim {}", env!("CARGO_PKG_VERSION"))
    );
    // Every option's variable is in --help, and a variable is read like its option.
    let out = Command::new(BIN).arg("--help").output().unwrap();
    let help = String::from_utf8_lossy(&out.stdout);
    for var in [
        "SADP_URSIM_BIND",
        "SADP_URSIM_PORT_BASE",
        "SADP_URSIM_POWERED",
        "SADP_URSIM_SCENE",
        "SADP_URSIM_SEED",
        "SADP_URSIM_SPEED",
    ] {
        assert!(help.contains(var), "{var} not in --help:\n{help}");
    }
    let out = Command::new(BIN)
        .env("SADP_URSIM_PORT_BASE", "seventy")
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.contains("\"seventy\""), "{err}");
    // Negative joint values are values, not options.
    let out = Command::new(BIN)
        .args(["--initial-q", "-1,2,3,4,5"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("is not 6 comma-separated numbers"), "{err}");
}

#[test]
fn serves_on_free_ports_and_takes_faults_on_the_control_channel() {
    let mut child = Command::new(BIN)
        .args(["--port-base", "0", "--powered"])
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let mut line = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    assert!(line.starts_with("sadp-ursim listening"), "{line}");
    let control = line
        .split("control ")
        .nth(1)
        .and_then(|rest| rest.split_whitespace().next())
        .unwrap()
        .to_owned();
    assert!(line.contains(" gripper 127.0.0.1:"), "{line}");
    let ask = |cmd: &str| {
        let mut s = TcpStream::connect(&control).unwrap();
        s.write_all(format!("{cmd}\n").as_bytes()).unwrap();
        let mut reply = String::new();
        BufReader::new(s).read_line(&mut reply).unwrap();
        reply.trim().to_owned()
    };
    assert!(ask("status").contains("safety_mode=1"));
    assert_eq!(ask("protective_stop"), "ok protective_stop");
    assert!(ask("status").contains("safety_mode=3"));
    assert!(ask("explode").starts_with("error unknown fault"));
    child.kill().unwrap();
    child.wait().unwrap();
}
