//! The real binary in a real terminal: tmux runs a command, the test types like an operator
//! (send-keys) and reads the screen (capture-pane).
//!
//! A terminal program gives no signal when it has redrawn, so [`Tmux::wait_for`] polls
//! capture-pane until the expected text appears (bounded by a deadline); a test never sleeps for
//! a fixed time to assume something happened.

use std::process::Command;
use std::time::{Duration, Instant};

/// A detached tmux session (120 × 36) running one command; killed on drop.
pub struct Tmux {
    session: String,
}

impl Tmux {
    /// Starts `cmd` in a new session named after `name` and this process.
    pub fn start(name: &str, cmd: &str) -> Self {
        let session = format!("sadp-e2e-{name}-{}", std::process::id());
        let status = Command::new("tmux")
            .args([
                "new-session",
                "-d",
                "-s",
                &session,
                "-x",
                "120",
                "-y",
                "36",
                cmd,
            ])
            .status()
            .expect("tmux is installed (make setup installs it)");
        assert!(status.success(), "tmux new-session failed");
        Self { session }
    }

    /// Sends keys by tmux name (`Enter`, `a`, `!`).
    pub fn keys(&self, keys: &[&str]) {
        let mut args = vec!["send-keys", "-t", &self.session];
        args.extend_from_slice(keys);
        let status = Command::new("tmux")
            .args(&args)
            .status()
            .expect("tmux send-keys");
        assert!(status.success());
    }

    /// Types `text` literally.
    pub fn literal(&self, text: &str) {
        let status = Command::new("tmux")
            .args(["send-keys", "-t", &self.session, "-l", text])
            .status()
            .expect("tmux send-keys -l");
        assert!(status.success());
    }

    /// The screen's text now.
    pub fn screen(&self) -> String {
        let out = Command::new("tmux")
            .args(["capture-pane", "-p", "-t", &self.session])
            .output()
            .expect("tmux capture-pane");
        String::from_utf8_lossy(&out.stdout).into_owned()
    }

    /// Polls the screen until `pred` holds; panics with the last screen after `limit`.
    pub fn wait_for(&self, what: &str, limit: Duration, pred: impl Fn(&str) -> bool) -> String {
        let deadline = Instant::now() + limit;
        loop {
            let s = self.screen();
            if pred(&s) {
                return s;
            }
            assert!(
                Instant::now() < deadline,
                "timed out waiting for {what}; screen:\n{s}"
            );
            std::thread::yield_now();
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    /// Types like an operator from the first screen: `i`, the instruction, Enter, waits for the
    /// plan, `a` accepts it; returns once the Rollout screen shows.
    pub fn plan_and_accept(&self, instruction: &str, limit: Duration) -> String {
        self.wait_for("the first screen", limit, |s| {
            s.contains("1:Plan") && s.contains("Task")
        });
        self.keys(&["i"]);
        self.literal(instruction);
        self.keys(&["Enter"]);
        self.wait_for("the plan", limit, |s| s.contains("Plan (review"));
        self.keys(&["a"]);
        self.wait_for("the rollout screen", limit, |s| s.contains("Rollout ["))
    }

    /// Whether the session still exists.
    pub fn alive(&self) -> bool {
        Command::new("tmux")
            .args(["has-session", "-t", &self.session])
            .status()
            .is_ok_and(|s| s.success())
    }
}

impl Drop for Tmux {
    fn drop(&mut self) {
        let _ = Command::new("tmux")
            .args(["kill-session", "-t", &self.session])
            .status();
    }
}
