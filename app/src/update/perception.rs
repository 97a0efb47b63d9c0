//! The perception screen: the camera's clusters, the plan's target objects and the operator's
//! picks. Capturing and picking run in the robot worker (the camera pipeline is the rollout's;
//! a pick is recorded in the open episode); its answer updates the pane.

use std::collections::BTreeMap;

use sadp_panes::Screen;
use sadp_panes::perception::{CameraLine, ClusterRow, TargetPick, TargetRow};
use sadp_perception::PerceptionListing;

use super::misrouted;
use crate::action::Action;
use crate::report::PerceptionReport;
use crate::state::AppState;
use crate::workers::perception::PerceptionCmd;
use crate::workers::robot::RobotCmd;

impl AppState {
    pub(super) fn update_perception(&mut self, action: Action) -> Option<Action> {
        let p = &mut self.ui.perception;
        match action {
            Action::CaptureClusters => self.robot(RobotCmd::Perception(PerceptionCmd::List)),
            Action::ClusterUp => p.selected = p.selected.saturating_sub(1),
            Action::ClusterDown => {
                p.selected = (p.selected + 1).min(p.clusters.len().saturating_sub(1));
            }
            Action::TargetNext => p.target = (p.target + 1).min(p.targets.len().saturating_sub(1)),
            Action::TargetPrev => p.target = p.target.saturating_sub(1),
            Action::PickSelected => {
                let (Some(target), Some(cluster)) =
                    (p.targets.get(p.target), p.clusters.get(p.selected))
                else {
                    let why = if p.targets.is_empty() {
                        "no target objects: plan a task first (Plan screen: i, p)"
                    } else {
                        "no cluster to pick: capture a frame first (c)"
                    };
                    self.warn(why);
                    return None;
                };
                let (object, index) = (target.object.clone(), cluster.index);
                return Some(Action::Pick(object, index));
            }
            Action::Pick(object, index) => self.pick(object, index),
            Action::ClearPicks => self.robot(RobotCmd::Perception(PerceptionCmd::ClearPicks)),
            other => return misrouted(&other),
        }
        None
    }

    /// Sends a pick; an object the plan does not name is refused here.
    fn pick(&mut self, object: String, index: usize) {
        let objects = self.target_objects();
        if !objects.is_empty() && !objects.contains(&object) {
            self.error(format!(
                "pick: the plan has no object {object:?} (its objects: {})",
                objects.join(", ")
            ));
            return;
        }
        self.robot(RobotCmd::Perception(PerceptionCmd::Pick { object, index }));
    }

    /// The objects of the plan (the accepted one, else the draft under review).
    fn target_objects(&self) -> Vec<String> {
        self.accepted
            .as_ref()
            .or(self.draft.as_ref())
            .map(|p| p.objects.clone())
            .unwrap_or_default()
    }

    /// Shows the camera pipeline's answer.
    pub(super) fn on_perception(&mut self, report: PerceptionReport) {
        match report {
            PerceptionReport::NoCamera(why) => {
                self.ui.perception.camera = CameraLine::NoCamera(why);
                self.ui.perception.clusters.clear();
            }
            PerceptionReport::Listing { listing, note } => {
                self.show_listing(&listing);
                if let Some(line) = note {
                    self.info(line);
                }
            }
            PerceptionReport::Cleared(line) => {
                self.picks.clear();
                self.sync_targets();
                self.info(line);
            }
            PerceptionReport::Failed(e) => {
                self.ui.perception.camera = CameraLine::Failed(e.clone());
                self.ui.perception.clusters.clear();
                self.error(format!("perception: {e}"));
            }
            // The listing on screen stays what it was.
            PerceptionReport::Refused(e) => self.error(format!("pick refused: {e}")),
        }
    }

    fn show_listing(&mut self, listing: &PerceptionListing) {
        let (w, h) = listing.image_size;
        let serial = listing.serial.as_deref().unwrap_or("(no serial)");
        let p = &mut self.ui.perception;
        p.camera = CameraLine::Camera(format!(
            "serial {serial}, {w}×{h}, frame at {:.2} s, {} clusters",
            listing.t,
            listing.clusters.len()
        ));
        p.clusters = listing
            .clusters
            .iter()
            .map(|c| ClusterRow {
                index: c.index,
                centroid: c.centroid,
                size: c.size,
                points: c.points,
            })
            .collect();
        p.selected = p.selected.min(p.clusters.len().saturating_sub(1));
        self.picks = listing.picks.clone();
        self.sync_targets();
    }

    /// Rebuilds the pane's target rows from the plan's objects and the last listing's picks.
    pub(crate) fn sync_targets(&mut self) {
        let picks: &BTreeMap<String, Option<usize>> = &self.picks;
        let targets: Vec<TargetRow> = self
            .target_objects()
            .into_iter()
            .map(|object| {
                let pick = match picks.get(&object) {
                    None => TargetPick::Unpicked,
                    Some(None) => TargetPick::Lost,
                    Some(Some(i)) => TargetPick::Cluster(*i),
                };
                TargetRow { object, pick }
            })
            .collect();
        let p = &mut self.ui.perception;
        p.target = p.target.min(targets.len().saturating_sub(1));
        p.targets = targets;
    }

    /// After a control step: the pane follows the newest frame while it is shown.
    pub(super) fn follow_perception(&mut self) {
        if self.ui.screen == Screen::Perception
            && matches!(self.ui.perception.camera, CameraLine::Camera(_))
        {
            self.robot(RobotCmd::Perception(PerceptionCmd::Latest));
        }
    }
}
