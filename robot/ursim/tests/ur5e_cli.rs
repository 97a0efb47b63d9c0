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
    let control = line.split("control ").nth(1).unwrap().trim().to_owned();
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
