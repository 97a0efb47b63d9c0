//! The calibration sidecar's process handling, with stand-in interpreters (shell scripts) that
//! misbehave: one that writes 2 MiB to stdout before reading 4 MiB of images from stdin (a pipe
//! deadlock when stdin is written first), and one that never answers.
#![allow(clippy::unwrap_used)]

use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use sadp_perception::calibration::{Board, Detection, GrayImage, Sidecar};
use sadp_robot::camera::Intrinsics;

fn script(dir: &Path, name: &str, body: &str) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, format!("#!/bin/sh\n{body}\n")).unwrap();
    std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o755)).unwrap();
    path
}

fn images() -> Vec<GrayImage> {
    (0..4)
        .map(|_| GrayImage {
            width: 1024,
            height: 1024,
            data: vec![128; 1024 * 1024],
        })
        .collect()
}

fn detect(sidecar: &Sidecar) -> Result<Vec<Detection>, String> {
    sidecar
        .detect(
            &Board::default(),
            &Intrinsics::d435_like(1024, 1024),
            1.0,
            &images(),
        )
        .map_err(|e| e.to_string())
}

#[test]
fn a_sidecar_that_talks_before_it_reads_does_not_deadlock_the_pipes() {
    let dir = tempfile::tempdir().unwrap();
    let found = r#"{"found": false, "reason": "stand-in"}"#;
    let python = script(
        dir.path(),
        "chatty-python",
        &format!(
            "head -c 2097152 /dev/zero | tr '\\0' 'x'; echo\n\
             head -c 1000 /dev/zero >&2\n\
             n=$(cat | wc -c)\n\
             echo '{{\"detections\": [{found}, {found}, {found}, {found}], \"read\": '$n'}}'"
        ),
    );
    let started = Instant::now();
    let found = detect(&Sidecar::new(&python).with_timeout(Duration::from_secs(60))).unwrap();
    assert_eq!(found.len(), 4);
    assert!(
        matches!(&found[0], Detection::Missing { reason } if reason == "stand-in"),
        "{found:?}"
    );
    assert!(started.elapsed() < Duration::from_secs(30));
}

#[test]
fn a_sidecar_that_never_answers_is_killed_at_its_timeout() {
    let dir = tempfile::tempdir().unwrap();
    let python = script(dir.path(), "stuck-python", "exec sleep 600");
    let started = Instant::now();
    let err = detect(&Sidecar::new(&python).with_timeout(Duration::from_millis(500))).unwrap_err();
    let took = started.elapsed();
    assert!(
        err.contains("stuck-python") && err.contains("did not answer within 0.5 s"),
        "{err}"
    );
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(took < Duration::from_secs(5), "{took:?}");
}
