//! The plan screen: the instruction, planning, reviewing and editing the draft, accepting it.

use sadp_core::TaskId;
use sadp_panes::Screen;

use super::misrouted;
use crate::action::Action;
use crate::plan_edit::PlanEdit;
use crate::state::{AppState, InputTarget};

impl AppState {
    pub(super) fn update_plan(&mut self, action: Action) -> Option<Action> {
        match action {
            Action::EditTask => {
                self.ui.screen = Screen::Plan;
                self.input = Some(InputTarget::Task);
                self.ui.task.editing = true;
                None
            }
            Action::SetTask(text) => {
                self.ui.task.input = text;
                None
            }
            Action::Plan => self.request_plan(),
            Action::PlanUp => {
                self.ui.plan.selected = self.ui.plan.selected.saturating_sub(1);
                None
            }
            Action::PlanDown => {
                let n = self.ui.plan.rows.len();
                self.ui.plan.selected = (self.ui.plan.selected + 1).min(n.saturating_sub(1));
                None
            }
            Action::PlanEditSelected => {
                if let Some(row) = self.ui.plan.rows.get(self.ui.plan.selected) {
                    self.ui.plan.editing = Some(row.text.clone());
                    self.input = Some(InputTarget::Reword(self.ui.plan.selected));
                }
                None
            }
            Action::PlanInsertAfterSelected => {
                let at = self.ui.plan.selected + 2;
                self.edit_plan(PlanEdit::Insert {
                    at,
                    text: "new subgoal".into(),
                });
                self.ui.plan.selected = at - 1;
                Some(Action::PlanEditSelected)
            }
            Action::PlanDeleteSelected => {
                let index = self.ui.plan.selected + 1;
                self.edit_plan(PlanEdit::Delete { index });
                None
            }
            Action::PlanMoveSelectedUp | Action::PlanMoveSelectedDown => {
                let index = self.ui.plan.selected + 1;
                let by = if action == Action::PlanMoveSelectedUp {
                    -1
                } else {
                    1
                };
                if self.edit_plan(PlanEdit::Move { index, by }) {
                    let n = self.ui.plan.rows.len();
                    self.ui.plan.selected = (index as i64 - 1 + by).clamp(0, n as i64 - 1) as usize;
                }
                None
            }
            Action::PlanReword(index, text) => {
                self.edit_plan(PlanEdit::Reword { index, text });
                None
            }
            Action::PlanInsert(at, text) => {
                self.edit_plan(PlanEdit::Insert { at, text });
                None
            }
            Action::PlanDelete(index) => {
                self.edit_plan(PlanEdit::Delete { index });
                None
            }
            Action::PlanMove(index, by) => {
                self.edit_plan(PlanEdit::Move { index, by });
                None
            }
            Action::PlanAccept => self.accept_plan(),
            other => misrouted(&other),
        }
    }

    fn request_plan(&mut self) -> Option<Action> {
        let instruction = self.ui.task.input.trim().to_owned();
        if instruction.is_empty() {
            self.warn("type an instruction first (i)");
            return None;
        }
        self.task = instruction.parse::<TaskId>().ok().or_else(|| {
            sadp_planner::BuiltinPlanner::new()
                .classify(&instruction)
                .ok()
        });
        self.ui.task.planning = true;
        self.info(format!("planning with {}…", self.workers.planner.name()));
        let objects: Vec<String> = self
            .task
            .map(|t| {
                sadp_planner::task_objects(t)
                    .iter()
                    .map(|s| (*s).to_owned())
                    .collect()
            })
            .unwrap_or_default();
        self.pending += 1;
        let spawned = crate::workers::planner::spawn(
            self.workers.planner.clone(),
            instruction,
            objects,
            self.workers.reports.clone(),
        );
        if let Err(e) = spawned {
            self.pending -= 1;
            self.ui.task.planning = false;
            self.error(format!("cannot start the planner thread: {e}"));
        }
        None
    }

    /// Applies a plan edit to the draft; errors go to the status line. Returns success.
    fn edit_plan(&mut self, edit: PlanEdit) -> bool {
        let Some(draft) = self.draft.as_ref() else {
            self.warn("no plan to edit: ask for a plan first (p)");
            return false;
        };
        match edit.apply(draft) {
            Ok(plan) => {
                self.draft = Some(plan);
                self.sync_plan();
                true
            }
            Err(e) => {
                self.error(e.to_string());
                false
            }
        }
    }

    fn accept_plan(&mut self) -> Option<Action> {
        let Some(plan) = self.draft.clone() else {
            self.warn("no plan to accept");
            return None;
        };
        if self.task.is_none() {
            self.error(format!(
                "cannot tell which simulator scene {:?} needs; use a known task",
                plan.instruction
            ));
            return None;
        }
        self.accepted = Some(plan);
        if let Some(task) = self.task {
            self.choose_policy(task);
        }
        self.sync_plan();
        self.ui.screen = Screen::Rollout;
        self.begin_episode(false)
    }
}
