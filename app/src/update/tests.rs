//! Tests of `update` and `on_event` without workers: the channels exist, nobody answers, so these check what
//! update does to the state and which commands it sends.

use std::sync::Arc;
use std::sync::mpsc;

use sadp_panes::Screen;
use sadp_panes::status::Level;

use crate::action::Action;
use crate::keymap::Keymap;
use crate::report::{Event, PolicyReport, Report};
use crate::state::{AppState, Settings, Workers};

pub(super) fn app() -> (AppState, mpsc::Receiver<crate::workers::robot::RobotCmd>) {
    let (robot, robot_rx) = mpsc::channel();
    let (io, io_rx) = mpsc::channel();
    std::mem::forget(io_rx);
    let (reports, _) = mpsc::channel();
    let workers = Workers {
        robot,
        io,
        planner: Arc::new(sadp_planner::BuiltinPlanner::new()),
        reports,
        stop: None,
    };
    let settings = Settings {
        data_dir: std::env::temp_dir(),
        policy: Some(crate::policy_choice::PolicySource {
            explicit: None,
            data_dir: std::env::temp_dir(),
            root: crate::assets::POLICIES.into(),
        }),
        seed: 0,
        paced: false,
        max_steps: 100,
    };
    (
        AppState::new(Keymap::defaults().unwrap(), workers, settings),
        robot_rx,
    )
}

pub(super) fn run(app: &mut AppState, a: Action) {
    let mut next = Some(a);
    while let Some(a) = next {
        next = app.update(a).unwrap();
    }
}

/// A worker event on the way (not ending a command, so `pending` is left alone).
pub(super) fn event(app: &mut AppState, e: Event) {
    app.report(Report::progress(e)).unwrap();
}

pub(super) fn planned(app: &mut AppState) {
    let plan = sadp_planner::plan_for_task(
        sadp_core::TaskId::PutRubbishInBin,
        "put the rubbish in the bin",
    )
    .unwrap();
    run(app, Action::SetTask("put the rubbish in the bin".into()));
    app.task = Some(sadp_core::TaskId::PutRubbishInBin);
    event(app, Event::PlanReady(Ok(plan)));
}

#[test]
fn typing_goes_to_the_instruction_and_enter_asks_for_a_plan() {
    let (mut app, _rx) = app();
    run(&mut app, Action::EditTask);
    assert_eq!(app.mode(), "text");
    for c in "open the drawer".chars() {
        run(&mut app, Action::InputChar(c));
    }
    run(&mut app, Action::InputBackspace);
    assert_eq!(app.ui.task.input, "open the drawe");
    run(&mut app, Action::InputSubmit);
    assert_eq!(app.mode(), "plan");
    assert!(app.ui.task.planning, "Enter asked the planner");
    assert_eq!(app.pending, 1);
}

#[test]
fn plan_edits_change_the_draft_and_errors_show_in_the_status_line() {
    let (mut app, _rx) = app();
    planned(&mut app);
    let n = app.ui.plan.rows.len();
    run(&mut app, Action::PlanReword(2, "lift it high".into()));
    assert_eq!(app.ui.plan.rows[1].text, "lift it high");
    run(
        &mut app,
        Action::PlanInsert(1, "look at the rubbish".into()),
    );
    assert_eq!(app.ui.plan.rows.len(), n + 1);
    assert_eq!(app.ui.plan.rows[0].text, "look at the rubbish");
    run(&mut app, Action::PlanMove(1, 1));
    assert_eq!(app.ui.plan.rows[1].text, "look at the rubbish");
    run(&mut app, Action::PlanDelete(2));
    assert_eq!(app.ui.plan.rows.len(), n);
    run(&mut app, Action::PlanDelete(99));
    let (level, text) = app.ui.status.message.clone().unwrap();
    assert_eq!(level, Level::Error);
    assert!(text.contains("subgoal 99 does not exist"), "{text}");
    assert_eq!(app.ui.plan.rows.len(), n, "a refused edit changes nothing");
    // Keyboard reword: e, type, Enter.
    run(&mut app, Action::PlanDown);
    run(&mut app, Action::PlanEditSelected);
    run(&mut app, Action::InputBackspace);
    run(&mut app, Action::InputChar('H'));
    run(&mut app, Action::InputSubmit);
    assert_eq!(app.ui.plan.rows[1].text, "lift it higH");
}

#[test]
fn accept_starts_an_episode_and_steps_go_to_the_robot_worker() {
    let (mut app, rx) = app();
    planned(&mut app);
    // The planned task's bundle is chosen (by the robot worker) while the plan is reviewed.
    assert!(matches!(
        rx.try_recv(),
        Ok(crate::workers::robot::RobotCmd::LoadPolicyFor {
            task: sadp_core::TaskId::PutRubbishInBin,
            ..
        })
    ));
    run(&mut app, Action::PlanAccept);
    assert_eq!(app.ui.screen, Screen::Rollout);
    assert!(app.ui.plan.accepted);
    assert!(matches!(
        rx.try_recv(),
        Ok(crate::workers::robot::RobotCmd::Begin { .. })
    ));
    run(&mut app, Action::Step(3));
    assert!(matches!(
        rx.try_recv(),
        Ok(crate::workers::robot::RobotCmd::Steps { n: 3, .. })
    ));
    // The UI answers at once while the worker is busy: a second run is refused, not queued.
    run(&mut app, Action::Run);
    assert!(rx.try_recv().is_err());
    run(&mut app, Action::Estop);
    assert!(matches!(
        rx.try_recv(),
        Ok(crate::workers::robot::RobotCmd::Estop)
    ));
    assert_eq!(app.ui.rollout.mode, sadp_panes::rollout::RunMode::EStopped);
}

#[test]
fn worker_errors_show_and_the_app_keeps_running() {
    let (mut app, _rx) = app();
    event(
        &mut app,
        Event::WorkerError("robot sim: connection lost".into()),
    );
    let (level, text) = app.ui.status.message.clone().unwrap();
    assert_eq!(level, Level::Error);
    assert!(text.contains("connection lost"));
    assert!(!app.quit);
    event(
        &mut app,
        Event::PlanReady(Err("LLM endpoint unreachable".into())),
    );
    assert!(
        app.ui
            .status
            .message
            .as_ref()
            .unwrap()
            .1
            .contains("LLM endpoint unreachable")
    );
}

#[test]
fn a_bundle_that_cannot_load_is_an_error_and_refuses_policy_steps() {
    let (mut app, rx) = app();
    planned(&mut app);
    run(&mut app, Action::PlanAccept);
    while rx.try_recv().is_ok() {}
    let why = "b/policy.json: field `dims.action`: expected 7 for relative actions, found 8";
    event(
        &mut app,
        Event::PolicyStatus(PolicyReport::Failed(why.into())),
    );
    assert_eq!(
        app.ui.status.message.clone(),
        Some((Level::Error, why.to_owned()))
    );
    assert!(matches!(
        &app.ui.rollout.policy,
        sadp_panes::rollout::PolicyLine::Missing(w) if w == why
    ));
    run(&mut app, Action::Step(40));
    assert!(
        rx.try_recv().is_err(),
        "no scripted hold steps in its place"
    );
    let (level, text) = app.ui.status.message.clone().unwrap();
    assert_eq!(level, Level::Error);
    assert!(text.starts_with("no policy to run: ") && text.contains("dims.action"));
    // A bundle that loads (with a note about the choice) clears it.
    event(
        &mut app,
        Event::PolicyStatus(PolicyReport::Loaded {
            line:
                "policies/default (multi-task fallback): default (sadp, absolute actions, tau 0.60)"
                    .into(),
            tau: 0.6,
            note: Some("no bundle for put_rubbish_in_bin: running the multi-task fallback".into()),
        }),
    );
    assert_eq!(app.ui.status.message.clone().unwrap().0, Level::Warn);
    assert!(matches!(
        &app.ui.rollout.policy,
        sadp_panes::rollout::PolicyLine::Loaded(l) if l.contains("multi-task fallback")
    ));
    run(&mut app, Action::Step(2));
    assert!(matches!(
        rx.try_recv(),
        Ok(crate::workers::robot::RobotCmd::Steps { n: 2, .. })
    ));
}

#[test]
fn the_help_line_follows_the_screen() {
    let (mut app, _rx) = app();
    assert!(
        app.ui.status.help.contains("a plan_accept"),
        "{}",
        app.ui.status.help
    );
    run(&mut app, Action::Screen(Screen::Rollout));
    assert!(
        app.ui.status.help.contains("s step_once"),
        "{}",
        app.ui.status.help
    );
}

/// A stop handle that records its calls and answers as told.
struct FakeStop {
    calls: std::sync::atomic::AtomicU32,
    confirm: bool,
}

impl sadp_robot::StopHandle for FakeStop {
    fn stop(&self) -> Result<(), sadp_robot::RobotError> {
        self.calls.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
        if self.confirm {
            Ok(())
        } else {
            Err(sadp_robot::RobotError::Fault(
                "stop NOT confirmed by the controller (dashboard down)".into(),
            ))
        }
    }
    fn is_stopped(&self) -> bool {
        self.calls.load(std::sync::atomic::Ordering::SeqCst) > 0
    }
}

#[test]
fn estop_calls_the_stop_handle_from_the_ui_thread_and_says_stopped_only_when_confirmed() {
    for confirm in [true, false] {
        let (mut app, rx) = app();
        let handle = Arc::new(FakeStop {
            calls: Default::default(),
            confirm,
        });
        app.workers.stop = Some(handle.clone());
        planned(&mut app);
        run(&mut app, Action::PlanAccept);
        run(&mut app, Action::Run);
        // The worker is busy with the run (nobody answers here): the stop does not wait for it.
        run(&mut app, Action::Estop);
        assert_eq!(handle.calls.load(std::sync::atomic::Ordering::SeqCst), 1);
        assert_eq!(app.ui.rollout.mode, sadp_panes::rollout::RunMode::EStopped);
        let (level, text) = app.ui.status.message.clone().unwrap();
        if confirm {
            assert_eq!(level, Level::Warn);
            assert!(
                text.contains("arm stopped") && text.contains("R recovers"),
                "{text}"
            );
        } else {
            assert_eq!(level, Level::Error);
            assert!(text.contains("NOT confirmed"), "{text}");
            assert!(!text.contains("arm stopped"), "{text}");
        }
        // The worker's report that the run ended comes after: it goes into the log, the status
        // line keeps the stop's confirmation (or its failure), the pane stays e-stopped.
        event(&mut app, Event::RunStopped("e-stop".into()));
        assert_eq!(app.ui.status.message.clone().unwrap(), (level, text));
        assert_eq!(app.ui.rollout.mode, sadp_panes::rollout::RunMode::EStopped);
        let logged: Vec<_> = app
            .ui
            .log
            .shown(false)
            .iter()
            .map(|e| e.text.clone())
            .collect();
        assert_eq!(logged.last().map(String::as_str), Some("run ended: e-stop"));
        // The worker still gets the e-stop (it ends the run and records the stop).
        let cmds: Vec<_> = rx.try_iter().collect();
        assert!(
            cmds.iter()
                .any(|c| matches!(c, crate::workers::robot::RobotCmd::Estop))
        );
        // Recovery is the operator's explicit action; a protective-stop unlock is a second one.
        run(&mut app, Action::Recover);
        run(&mut app, Action::UnlockProtectiveStop);
        let recoveries: Vec<bool> = rx
            .try_iter()
            .filter_map(|c| match c {
                crate::workers::robot::RobotCmd::Recover(r) => Some(r.unlock_protective_stop),
                _ => None,
            })
            .collect();
        assert_eq!(recoveries, vec![false, true]);
        event(&mut app, Event::Recovered("ur5e recovered".into()));
        assert_eq!(app.ui.rollout.mode, sadp_panes::rollout::RunMode::Paused);
    }
}

/// When a run ends after the last subgoal, the status line and the rollout pane say what the
/// robot's judge decided; a new episode forgets it.
#[test]
fn the_judges_verdict_is_shown_when_the_run_ends() {
    let (mut app, _rx) = app();
    planned(&mut app);
    run(&mut app, Action::PlanAccept);
    app.ui.rollout.n_subgoals = 4;
    app.set_active(None);
    event(&mut app, Event::Judged(false));
    event(
        &mut app,
        Event::RunStopped("all subgoals done after 9 steps".into()),
    );
    assert_eq!(app.ui.rollout.mode, sadp_panes::rollout::RunMode::Done);
    assert_eq!(app.ui.rollout.judged, Some(false));
    let (_, text) = app.ui.status.message.clone().unwrap();
    assert_eq!(
        text,
        "all subgoals done after 9 steps; judged: task NOT achieved"
    );
    run(&mut app, Action::Reset);
    assert_eq!(app.ui.rollout.judged, None);
}

/// The status line shows only the latest message; the event log keeps an error's whole cause
/// after a later notice has replaced it, and opens over the screen with it.
#[test]
fn an_errors_cause_survives_a_later_info_message_in_the_log() {
    let (mut app, _rx) = app();
    run(&mut app, Action::Screen(Screen::Rollout));
    let cause = "step 22: applying the action: ur5e: link: no RTDE state for 612 ms (late \
                 threshold 500 ms): reading the RTDE state: Connection reset by peer (os error \
                 104)";
    event(&mut app, Event::WorkerError(cause.into()));
    event(
        &mut app,
        Event::RunStopped("stopped by an error after 22 steps".into()),
    );
    let (level, text) = app.ui.status.message.clone().unwrap();
    assert_eq!(
        (level, text.as_str()),
        (Level::Info, "stopped by an error after 22 steps")
    );
    assert!(
        app.ui.status.log_hint.starts_with("l log: ") && app.ui.status.log_hint.contains("1 error"),
        "{}",
        app.ui.status.log_hint
    );
    let errors: Vec<_> = app
        .ui
        .log
        .shown(true)
        .iter()
        .map(|e| e.text.clone())
        .collect();
    assert_eq!(errors, [cause], "the whole cause, not cut");
    // The log key from the rollout screen opens the view; its keys drive it.
    let key = crate::keymap::Key::parse("l").unwrap();
    let open = app.keymap.lookup(app.mode(), key).unwrap();
    run(&mut app, open);
    assert_eq!(app.mode(), "log");
    assert!(
        app.ui.status.help.contains("e log_errors_only"),
        "{}",
        app.ui.status.help
    );
    let screen = crate::view::screen_text(&app, (100, 30));
    assert!(screen.contains("Event log"), "{screen}");
    assert!(
        screen.contains("Connection reset by peer"),
        "wrapped, not cut:\n{screen}"
    );
    run(&mut app, Action::LogErrorsOnly);
    run(&mut app, Action::LogHome);
    assert_eq!(app.ui.log_view.back, 0, "one error: nothing to scroll");
    run(&mut app, Action::CloseLog);
    assert_eq!(app.mode(), "rollout");
}

/// The log is bounded: the oldest messages go, counted, and the status line says how many more
/// there are; scrolling stops at the oldest kept message.
#[test]
fn the_event_log_keeps_the_newest_thousand_messages_and_scrolls_within_them() {
    let (mut app, _rx) = app();
    run(&mut app, Action::Resize(100, 30));
    let n = sadp_panes::event_log::CAPACITY + 5;
    for i in 0..n {
        app.info(format!("message {i}"));
    }
    let log = &app.ui.log;
    assert_eq!(log.len(), sadp_panes::event_log::CAPACITY);
    assert_eq!(log.dropped(), 5);
    assert_eq!(log.entries().next().unwrap().text, "message 5");
    assert_eq!(
        log.entries().last().unwrap().text,
        format!("message {}", n - 1)
    );
    assert_eq!(
        app.ui.status.log_hint,
        format!(
            "l log: {} more",
            sadp_panes::event_log::CAPACITY as u64 + log.dropped() - 1
        )
    );
    run(&mut app, Action::ToggleLog);
    assert!(
        app.ui.status.log_hint.is_empty(),
        "no hint while the log is open"
    );
    run(&mut app, Action::LogPageUp);
    assert_eq!(app.ui.log_view.back, 10);
    run(&mut app, Action::LogUp);
    run(&mut app, Action::LogDown);
    run(&mut app, Action::LogDown);
    assert_eq!(app.ui.log_view.back, 9);
    // Home: the oldest kept message at the top of the (100 × 30) screen; further up changes
    // nothing, one down moves the view.
    run(&mut app, Action::LogHome);
    let top = app.ui.log_view.back;
    let screen = crate::view::screen_text(&app, (100, 30));
    assert!(screen.contains(" message 5 "), "{screen}");
    run(&mut app, Action::LogUp);
    assert_eq!(app.ui.log_view.back, top);
    run(&mut app, Action::LogDown);
    assert_eq!(app.ui.log_view.back, top - 1);
    assert!(!crate::view::screen_text(&app, (100, 30)).contains(" message 5 "));
    run(&mut app, Action::LogEnd);
    assert_eq!(app.ui.log_view.back, 0);
    run(&mut app, Action::ToggleLog);
    assert!(!app.ui.log_view.open);
}

/// Recover and unlock say in the log what was asked and what the robot did.
#[test]
fn recover_and_unlock_say_in_the_log_what_they_did() {
    let (mut app, rx) = app();
    run(&mut app, Action::Recover);
    run(&mut app, Action::UnlockProtectiveStop);
    let unlocks: Vec<bool> = rx
        .try_iter()
        .map(|cmd| match cmd {
            crate::workers::robot::RobotCmd::Recover(r) => r.unlock_protective_stop,
            _ => panic!("only recoveries were asked for"),
        })
        .collect();
    assert_eq!(unlocks, [false, true]);
    event(
        &mut app,
        Event::Recovered("recover and unlock: sim recovered, protective stop unlocked".into()),
    );
    let texts: Vec<_> = app.ui.log.entries().map(|e| e.text.clone()).collect();
    let n = texts.len();
    assert!(
        texts[n - 3].starts_with("recover: clearing the stop"),
        "{texts:?}"
    );
    assert!(
        texts[n - 2].starts_with("recover and unlock: clearing"),
        "{texts:?}"
    );
    assert!(
        texts[n - 1].contains("protective stop unlocked"),
        "{texts:?}"
    );
}

/// `T` on the Queue screen names the command for the last export, with two processes where the
/// machine has two cores.
#[test]
fn the_train_hint_names_the_last_export_and_two_processes_on_two_cores() {
    let (mut app, _rx) = app();
    app.ui.queue.last_export = Some("/data/exports/set-1".into());
    run(&mut app, Action::Train);
    let last = app
        .ui
        .log
        .entries()
        .last()
        .map(|e| e.text.clone())
        .unwrap_or_default();
    let two = std::thread::available_parallelism().is_ok_and(|n| n.get() > 1);
    let want = if two {
        "`sadp-tui train /data/exports/set-1 --procs 2`"
    } else {
        "`sadp-tui train /data/exports/set-1`"
    };
    assert!(last.contains(want), "{last}");
}
