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

/// Takeover in a real terminal: the shipped policy steps, `o` hands the arm to the operator
/// (Teleop, `TAKEOVER`, no reset: the step count goes on), a jog moves it, `s` is refused while
/// the operator has the arm, `o` hands back and `s` steps the policy again; `w` saves one episode.
#[test]
fn takeover_and_hand_back_in_tmux() {
    let ws = Workspace::new();
    let bin = sadp_tui();
    let cmd = format!(
        "{} --robot sim --store {} --policy {} ; echo sadp-tui-exited-$? ; sleep 30",
        bin.display(),
        ws.data().display(),
        sadp_e2e::workspace_root()
            .join("policies/put_rubbish_in_bin")
            .display()
    );
    let tmux = Tmux::start("takeover", &cmd);
    let limit = Duration::from_secs(60);
    tmux.plan_and_accept("put the rubbish in the bin", limit);
    tmux.wait_for("the policy", limit, |s| {
        s.contains("policies/put_rubbish_in_bin: ")
    });
    for _ in 0..3 {
        tmux.keys(&["s"]);
    }
    tmux.wait_for("three policy steps", limit, |s| s.contains("step 3/"));
    tmux.keys(&["o"]);
    let taken = tmux.wait_for("the takeover", limit, |s| s.contains("TAKEOVER"));
    assert!(taken.contains("takeover after step 3"), "{taken}");
    tmux.keys(&["PageDown"]);
    tmux.wait_for("an operator step", limit, |s| s.contains("step 4"));
    tmux.keys(&["2"]);
    tmux.wait_for("the rollout screen", limit, |s| {
        s.contains("OPERATOR has the arm")
    });
    tmux.keys(&["s"]);
    tmux.wait_for("the refusal", limit, |s| {
        s.contains("the operator has the arm: hand it back")
    });
    tmux.keys(&["3", "o"]);
    let back = tmux.wait_for("the hand-back", limit, |s| {
        s.contains("handed back after step 4")
    });
    assert!(back.contains("Rollout ["), "{back}");
    tmux.keys(&["s"]);
    tmux.wait_for("a policy step again", limit, |s| s.contains("step 5/"));
    tmux.keys(&["w"]);
    tmux.wait_for("saved", limit, |s| s.contains("saved to the store"));
    tmux.keys(&["q"]);
    let exited = tmux.wait_for("exit", limit, |s| s.contains("sadp-tui-exited-"));
    assert!(exited.contains("sadp-tui-exited-0"), "{exited}");
    assert_eq!(ws.episode_files().len(), 1, "one episode, never reset");
}
