//! The teleop screen: demonstrations driven by the keyboard or the gamepad, with the operator
//! marking subgoal ends.

use super::misrouted;
use crate::action::Action;
use crate::state::AppState;
use crate::teleop::jog_twist;
use crate::workers::robot::{RobotCmd, StepDrive};
use sadp_panes::Screen;

impl AppState {
    pub(super) fn update_teleop(&mut self, action: Action) -> Option<Action> {
        match action {
            Action::TeleopStart if self.recording.as_ref().is_some_and(|r| r.operator) => {
                self.warn("taken over: o hands back to the policy, f saves this episode");
                None
            }
            Action::TeleopStart => {
                self.ui.screen = Screen::Teleop;
                self.begin_episode(true)
            }
            Action::HandBack => {
                if self.recording.as_ref().is_some_and(|r| r.operator) {
                    self.robot(RobotCmd::Operator(false));
                } else {
                    self.warn(
                        "nothing to hand back: take over a policy episode first (o on Rollout)",
                    );
                }
                None
            }
            Action::Twist(vx, vy, vz, wx, wy, wz) => {
                let t = [vx, vy, vz, wx, wy, wz];
                if t.iter().all(|v| v.is_finite()) {
                    self.stick_twist = t;
                    self.ui.teleop.twist = t;
                } else {
                    self.error("twist: every value must be finite");
                }
                None
            }
            Action::TeleopStep(n) => self.teleop_steps(n, self.stick_twist),
            Action::Jog(axis) => match jog_twist(&axis) {
                Some(t) => self.teleop_steps(1, t),
                None => {
                    self.error(format!(
                        "jog {axis:?}: expected x+, x-, y+, y-, z+, z-, yaw+ or yaw-"
                    ));
                    None
                }
            },
            Action::GripperToggle => {
                self.ui.teleop.gripper_open = !self.ui.teleop.gripper_open;
                self.teleop_steps(1, [0.0; 6])
            }
            Action::MarkSubgoalEnd => {
                if self.recording.is_none() {
                    self.error("not recording: start a demonstration first (t)");
                } else {
                    self.robot(RobotCmd::Mark);
                }
                None
            }
            Action::Unmark => {
                if let Some(r) = self.recording.as_mut() {
                    r.marks.pop();
                    self.ui.teleop.marks = r.marks.clone();
                    self.ui.teleop.current = r.marks.len();
                }
                None
            }
            // Success is the robot's judge's verdict (None where no judge sees the scene).
            Action::TeleopFinish => self.finish_episode(None),
            other => misrouted(&other),
        }
    }

    fn teleop_steps(&mut self, n: u32, twist: [f32; 6]) -> Option<Action> {
        if !self
            .recording
            .as_ref()
            .is_some_and(|r| r.teleop || r.operator)
        {
            self.warn("start a demonstration first (t), or take over a policy episode (o)");
            return None;
        }
        self.ui.teleop.twist = twist;
        self.robot(RobotCmd::Steps {
            n,
            drive: StepDrive::Teleop {
                twist,
                gripper_open: self.ui.teleop.gripper_open,
            },
            until_done: false,
            paced: self.settings.paced && n > 1,
        });
        None
    }
}
