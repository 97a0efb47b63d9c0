//! The real binary in a real terminal: tmux runs `sadp-tui`, the test types like an operator
//! (send-keys) and reads the screen (capture-pane). Task entry → plan → accept → a few steps →
//! quit.

use std::time::Duration;

use sadp_e2e::tmux::Tmux;
use sadp_e2e::{Workspace, sadp_tui};

#[test]
fn task_entry_steps_and_quit_in_tmux() {
    let ws = Workspace::new();
    let bin = sadp_tui();
    let cmd = format!(
        "{} --robot sim --store {} --no-policy ; echo sadp-tui-exited-$? ; sleep 30",
        bin.display(),
        ws.data().display()
    );
    let tmux = Tmux::start("sim", &cmd);
    let limit = Duration::from_secs(30);
    let first = tmux.wait_for("the first screen", limit, |s| {
        s.contains("1:Plan") && s.contains("Task")
    });
    assert!(first.contains("Instruction:"), "{first}");
    tmux.keys(&["i"]);
    tmux.literal("put the rubbish in the bin");
    tmux.keys(&["Enter"]);
    let planned = tmux.wait_for("the plan", limit, |s| s.contains("Plan (review"));
    assert!(planned.contains("grasp the rubbish"), "{planned}");
    tmux.keys(&["a"]);
    tmux.wait_for("the rollout screen", limit, |s| s.contains("Rollout ["));
    for _ in 0..3 {
        tmux.keys(&["s"]);
    }
    let stepped = tmux.wait_for("three steps", limit, |s| s.contains("step 3/"));
    assert!(
        stepped.contains("subgoal 1/4: grasp the rubbish"),
        "{stepped}"
    );
    // The help line is generated from the keymap.
    assert!(stepped.contains("s step_once"), "{stepped}");
    // The status line says the event log holds more; `l` opens it over the screen with every
    // message so far, `e` keeps the errors (none here), esc closes it.
    assert!(stepped.contains("l log: "), "{stepped}");
    tmux.keys(&["l"]);
    let log = tmux.wait_for("the event log", limit, |s| s.contains("Event log"));
    assert!(log.contains("plan with 4 subgoals"), "{log}");
    assert!(log.contains("e log_errors_only"), "{log}");
    tmux.keys(&["e"]);
    tmux.wait_for("only errors", limit, |s| s.contains("no errors"));
    tmux.keys(&["Escape"]);
    tmux.wait_for("the rollout screen again", limit, |s| {
        s.contains("Rollout [") && !s.contains("Event log")
    });
    tmux.keys(&["q"]);
    let exited = tmux.wait_for("exit", limit, |s| s.contains("sadp-tui-exited-"));
    assert!(exited.contains("sadp-tui-exited-0"), "{exited}");
    assert!(tmux.alive());
}
