//! Takeover on the Rollout screen, without workers: which commands go to the robot worker, what
//! the screens show, and that nothing runs the policy while the operator has the arm.

use sadp_panes::Screen;

use super::tests::{app, event, planned, run};
use crate::action::Action;
use crate::report::Event;
use crate::workers::robot::{RobotCmd, StepDrive};

fn drain(rx: &std::sync::mpsc::Receiver<RobotCmd>) -> Vec<RobotCmd> {
    rx.try_iter().collect()
}

#[test]
fn take_over_hands_the_episode_to_teleop_and_back_without_a_reset() {
    let (mut app, rx) = app();
    planned(&mut app);
    run(&mut app, Action::PlanAccept);
    run(&mut app, Action::Step(5));
    drain(&rx);

    run(&mut app, Action::TakeOver);
    let cmds = drain(&rx);
    assert!(
        matches!(cmds.as_slice(), [RobotCmd::Operator(true)]),
        "one command, no reset (Begin)"
    );
    // The worker ends the run the takeover interrupted, then confirms.
    event(
        &mut app,
        Event::RunStopped("interrupted after 5 steps".into()),
    );
    event(
        &mut app,
        Event::Control {
            operator: true,
            step: 5,
        },
    );
    assert_eq!(app.ui.screen, Screen::Teleop);
    assert!(app.ui.teleop.takeover && app.ui.teleop.recording);
    assert_eq!(app.ui.rollout.operator_since, Some(5));

    // The policy does not run while the operator has the arm; teleop steps do.
    run(&mut app, Action::Step(1));
    run(&mut app, Action::Run);
    assert!(drain(&rx).is_empty(), "no policy step while taken over");
    run(&mut app, Action::Jog("z-".into()));
    assert!(matches!(
        drain(&rx).as_slice(),
        [RobotCmd::Steps {
            n: 1,
            drive: StepDrive::Teleop { .. },
            ..
        }]
    ));
    // A new demonstration would reset the scene: refused while taken over.
    run(&mut app, Action::TeleopStart);
    assert!(drain(&rx).is_empty());
    run(&mut app, Action::MarkSubgoalEnd);
    assert!(matches!(drain(&rx).as_slice(), [RobotCmd::Mark]));

    run(&mut app, Action::HandBack);
    assert!(matches!(drain(&rx).as_slice(), [RobotCmd::Operator(false)]));
    event(
        &mut app,
        Event::Control {
            operator: false,
            step: 7,
        },
    );
    assert_eq!(app.ui.screen, Screen::Rollout);
    assert!(!app.ui.teleop.takeover);
    assert_eq!(app.ui.rollout.operator_since, None);
    run(&mut app, Action::Step(2));
    assert!(matches!(
        drain(&rx).as_slice(),
        [RobotCmd::Steps {
            n: 2,
            drive: StepDrive::PolicyOrHold,
            ..
        }]
    ));
    assert_eq!(app.recording.as_ref().map(|r| r.takeovers), Some(1));

    // Saved while taken over: the takeover ends with its episode.
    run(&mut app, Action::TakeOver);
    event(
        &mut app,
        Event::Control {
            operator: true,
            step: 9,
        },
    );
    run(&mut app, Action::TeleopFinish);
    assert!(matches!(
        drain(&rx).as_slice(),
        [RobotCmd::Operator(true), RobotCmd::Finish { .. }]
    ));
    event(
        &mut app,
        Event::EpisodeClosed {
            path: std::env::temp_dir().join("x.mcap"),
            frames: 9,
            source: sadp_core::FrameSource::Policy,
            success: None,
        },
    );
    assert!(!app.ui.teleop.takeover);
    assert_eq!(app.ui.rollout.operator_since, None);
    assert!(app.recording.is_none());
}

#[test]
fn nothing_to_take_over_or_hand_back_is_said_not_sent() {
    let (mut app, rx) = app();
    run(&mut app, Action::TakeOver);
    run(&mut app, Action::HandBack);
    assert!(drain(&rx).is_empty());
    // A teleop demonstration is the operator's already.
    planned(&mut app);
    run(&mut app, Action::TeleopStart);
    drain(&rx);
    run(&mut app, Action::TakeOver);
    assert!(drain(&rx).is_empty());
}
