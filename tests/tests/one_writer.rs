//! One writer per data folder (issue 17): a second `sadp-tui` that would write to a data folder
//! another one holds is refused with one line naming the holder and exits non-zero, having done
//! nothing; after the holder is SIGKILLed the kernel has dropped its lock and the folder opens
//! again. Real processes, real SQLite: the holder is a headless workstation blocked reading its
//! script from a FIFO (it takes the lock before it reads anything).

use std::path::Path;
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

use sadp_e2e::{Workspace, assert_ok, sadp_tui};
use sadp_sessions::{LOCK_FILE, Store};

/// Kills the holder if the test fails half-way.
struct Holder(Child);

impl Drop for Holder {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn tui(data: &Path, args: &[&str]) -> Output {
    Command::new(sadp_tui())
        .arg("--store")
        .arg(data)
        .args(args)
        .env_remove("RUST_LOG")
        .output()
        .expect("run sadp-tui")
}

/// A headless workstation on `data` that holds the lock until killed: its script is a FIFO
/// nobody writes to.
fn hold(ws: &Workspace) -> Holder {
    let fifo = ws.dir.path().join("blocked.script");
    let made = Command::new("mkfifo").arg(&fifo).status().expect("mkfifo");
    assert!(made.success(), "mkfifo {}", fifo.display());
    let child = Command::new(sadp_tui())
        .arg("--store")
        .arg(ws.data())
        .args(["--headless", "--no-policy", "--script"])
        .arg(&fifo)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("spawn sadp-tui");
    let holder = Holder(child);
    // The lock file names the holder once it holds the lock.
    let lock = ws.data().join(LOCK_FILE);
    let want = format!("pid={}\n", holder.0.id());
    let deadline = Instant::now() + Duration::from_secs(60);
    while !std::fs::read_to_string(&lock).is_ok_and(|t| t.contains(&want)) {
        assert!(
            Instant::now() < deadline,
            "the holder never took {}",
            lock.display()
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    holder
}

fn refused_line(out: &Output, ws: &Workspace, pid: u32) -> String {
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(!out.status.success(), "a second writer ran: {stderr}");
    let lines: Vec<&str> = stderr.lines().collect();
    assert_eq!(lines.len(), 1, "one line: {stderr}");
    let expected = format!(
        "sadp-tui: data folder {} is in use by another sadp-tui (pid {pid}, since ",
        ws.data().display()
    );
    assert!(lines[0].starts_with(&expected), "{stderr}");
    assert!(lines[0].contains("it runs a headless script"), "{stderr}");
    lines[0].to_owned()
}

#[test]
fn a_second_writer_is_refused_and_the_folder_opens_again_after_a_sigkill() {
    let ws = Workspace::new();
    // A store with one recorded episode, so "nothing lost" has something to lose.
    let generated = tui(
        &ws.data(),
        &[
            "generate",
            "--task",
            "put_rubbish_in_bin",
            "--episodes",
            "1",
            "--seed",
            "0",
            "--quiet",
        ],
    );
    assert_ok(&generated);
    let before = Store::open(&ws.data())
        .expect("store")
        .episodes()
        .expect("episodes");
    assert_eq!(before.len(), 1);
    let files_before = ws.episode_files();

    let mut holder = hold(&ws);
    let pid = holder.0.id();
    // Every writing command is refused, with the same line.
    let script = ws.dir.path().join("quit.script");
    std::fs::write(&script, "quit\n").expect("script");
    let second_tui = tui(
        &ws.data(),
        &[
            "--headless",
            "--no-policy",
            "--script",
            script.to_str().expect("utf-8"),
        ],
    );
    refused_line(&second_tui, &ws, pid);
    let second_gen = tui(
        &ws.data(),
        &[
            "generate",
            "--task",
            "put_rubbish_in_bin",
            "--episodes",
            "1",
            "--quiet",
        ],
    );
    refused_line(&second_gen, &ws, pid);
    let review = tui(&ws.data(), &["review", "--accept-unreviewed", "--queue"]);
    refused_line(&review, &ws, pid);
    // Nothing was written by the refused ones.
    assert_eq!(ws.episode_files(), files_before);
    let during = Store::open(&ws.data())
        .expect("store")
        .episodes()
        .expect("episodes");
    assert_eq!(during, before, "the store is as it was");

    // SIGKILL: no handler runs, the kernel drops the lock.
    holder.0.kill().expect("SIGKILL the holder");
    holder.0.wait().expect("reap the holder");
    let review = tui(&ws.data(), &["review", "--accept-unreviewed", "--queue"]);
    assert_ok(&review);
    let after = Store::open(&ws.data())
        .expect("store")
        .episodes()
        .expect("episodes");
    assert_eq!(after.len(), 1);
    assert_eq!(after[0].review.as_str(), "accepted");
    let lock = std::fs::read_to_string(ws.data().join(LOCK_FILE)).expect("lock file");
    assert!(
        lock.contains("command=review"),
        "the last writer named itself: {lock}"
    );
}
