//! The queue screen: export the retraining queue, pick and deploy a bundle. Training itself runs
//! outside the workstation (`sadp-tui train`); the `train` action says how.

use super::misrouted;
use crate::action::Action;
use crate::state::AppState;
use crate::workers::io::IoCmd;
use crate::workers::robot::RobotCmd;

impl AppState {
    pub(super) fn update_queue(&mut self, action: Action) -> Option<Action> {
        match action {
            Action::Export => {
                self.io(IoCmd::Export);
                None
            }
            Action::Train => {
                let set = self
                    .ui
                    .queue
                    .last_export
                    .as_deref()
                    .unwrap_or("<export folder>");
                // Two data-parallel processes where two cores are free (docs/OPERATOR.md).
                let two_cores = std::thread::available_parallelism().is_ok_and(|n| n.get() > 1);
                let procs = if two_cores { " --procs 2" } else { "" };
                self.warn(format!(
                    "training runs outside the workstation: `sadp-tui train {set}{procs}` (see \
                     docs/OPERATOR.md); the queue shows its progress when you return here"
                ));
                None
            }
            Action::BundleUp => {
                self.ui.queue.selected_bundle = self.ui.queue.selected_bundle.saturating_sub(1);
                None
            }
            Action::BundleDown => {
                let n = self.ui.queue.bundles.len();
                self.ui.queue.selected_bundle =
                    (self.ui.queue.selected_bundle + 1).min(n.saturating_sub(1));
                None
            }
            Action::DeploySelected => {
                match self.ui.queue.bundles.get(self.ui.queue.selected_bundle) {
                    Some(b) => {
                        let (id, path) = (b.id.clone(), b.path.clone());
                        self.io(IoCmd::Deploy(id));
                        // Runs now; another task planned later gets its own choice.
                        self.policy_task = self.task;
                        self.ui.rollout.policy = sadp_panes::rollout::PolicyLine::Loading;
                        self.robot(RobotCmd::LoadPolicy(path.into()));
                        None
                    }
                    None => {
                        self.warn("no bundle to deploy");
                        None
                    }
                }
            }
            other => misrouted(&other),
        }
    }
}
