//! Gamepad teleop via gilrs: sticks become a TCP twist, buttons become actions. Runs in its own
//! thread and reports like every worker: buttons and sticks as [`Event::Input`] actions, the
//! device it found as [`Event::DeviceStatus`].
//!
//! Mapping: left stick = x / y, right stick vertical = z, right stick horizontal = yaw;
//! South (A) = gripper toggle, right bumper (RB) = mark subgoal end, North (Y) = finish the
//! demonstration, East (B) = e-stop, Start = start a demonstration, West (X) = take over the
//! running policy episode, Select (Back) = hand it back to the policy.

use std::sync::mpsc::Sender;
use std::time::Duration;

use gilrs::{Axis, Button, EventType, Gilrs};

use crate::action::Action;
use crate::report::{Event, Report};
use crate::teleop::{JOG_SPEED, JOG_YAW, stick};

/// Starts the gamepad thread (never blocks); it reports the device it found.
pub(crate) fn start(tx: Sender<Report>) {
    let note = |tx: &Sender<Report>, text: String| {
        let _ = tx.send(Report::progress(Event::DeviceStatus(text)));
    };
    let thread_tx = tx.clone();
    // gilrs is created on its own thread (it need not be Send).
    let spawned = std::thread::Builder::new()
        .name("sadp-gamepad".into())
        .spawn(move || {
            let gilrs = match Gilrs::new() {
                Ok(g) => g,
                Err(e) => {
                    return note(
                        &thread_tx,
                        format!("keyboard (no gamepad support here: {e})"),
                    );
                }
            };
            let names: Vec<String> = gilrs.gamepads().map(|(_, g)| g.name().to_owned()).collect();
            note(
                &thread_tx,
                if names.is_empty() {
                    "keyboard (no gamepad connected)".to_owned()
                } else {
                    format!("gamepad: {}", names.join(", "))
                },
            );
            poll(gilrs, thread_tx);
        });
    if let Err(e) = spawned {
        note(
            &tx,
            format!("keyboard (gamepad thread failed to start: {e})"),
        );
    }
}

fn poll(mut gilrs: Gilrs, tx: Sender<Report>) {
    let mut axes = [0f32; 4];
    loop {
        let mut twist_changed = false;
        while let Some(ev) = gilrs.next_event_blocking(Some(Duration::from_millis(50))) {
            let action = match ev.event {
                EventType::ButtonPressed(Button::South, _) => Some(Action::GripperToggle),
                EventType::ButtonPressed(Button::RightTrigger, _) => Some(Action::MarkSubgoalEnd),
                EventType::ButtonPressed(Button::North, _) => Some(Action::TeleopFinish),
                EventType::ButtonPressed(Button::East, _) => Some(Action::Estop),
                EventType::ButtonPressed(Button::Start, _) => Some(Action::TeleopStart),
                // Takeover of a running policy episode, and the hand-back.
                EventType::ButtonPressed(Button::West, _) => Some(Action::TakeOver),
                EventType::ButtonPressed(Button::Select, _) => Some(Action::HandBack),
                EventType::AxisChanged(axis, value, _) => {
                    let i = match axis {
                        Axis::LeftStickX => Some(0),
                        Axis::LeftStickY => Some(1),
                        Axis::RightStickY => Some(2),
                        Axis::RightStickX => Some(3),
                        _ => None,
                    };
                    if let Some(i) = i {
                        axes[i] = value;
                        twist_changed = true;
                    }
                    None
                }
                _ => None,
            };
            if let Some(a) = action
                && tx.send(Report::progress(Event::Input(a))).is_err()
            {
                return;
            }
        }
        if twist_changed {
            let a = Action::Twist(
                stick(axes[0], JOG_SPEED),
                stick(axes[1], JOG_SPEED),
                stick(axes[2], JOG_SPEED),
                0.0,
                0.0,
                -stick(axes[3], JOG_YAW),
            );
            if tx.send(Report::progress(Event::Input(a))).is_err() {
                return;
            }
        }
    }
}
