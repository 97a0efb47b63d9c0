//! Edits of a draft plan (reword, insert, delete, move a subgoal), as one type with a typed
//! error. Indices are 1-based, as on screen and in scripts. An edit never changes the plan it is
//! applied to: it returns a new, validated plan or says why not.

use sadp_core::{Plan, Subgoal};

/// One plan edit.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum PlanEdit {
    /// Rewords subgoal `index`.
    Reword {
        index: usize,
        text: String,
    },
    /// Inserts a subgoal at position `at` (1..=len+1); primitive and target are copied from the
    /// subgoal it follows (the first one when inserted at the top).
    Insert {
        at: usize,
        text: String,
    },
    Delete {
        index: usize,
    },
    /// Moves subgoal `index` by `by` places (negative: up).
    Move {
        index: usize,
        by: i64,
    },
}

/// Why an edit was refused (the plan is unchanged).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub(crate) enum PlanEditError {
    #[error("{edit}: subgoal {index} does not exist (1..={len})")]
    NoSuchSubgoal {
        edit: &'static str,
        index: usize,
        len: usize,
    },
    #[error("plan_insert: position {at} is outside 1..={}", len + 1)]
    InsertOutside { at: usize, len: usize },
    #[error("plan_delete: a plan needs at least one subgoal")]
    LastSubgoal,
    #[error("plan_move: subgoal {index} cannot move by {by}")]
    CannotMove { index: usize, by: i64 },
    /// The edited plan does not validate.
    #[error("{0}")]
    Invalid(String),
}

impl PlanEdit {
    /// The script name of the edit (`plan_reword`, …), used in errors.
    pub(crate) fn name(&self) -> &'static str {
        match self {
            Self::Reword { .. } => "plan_reword",
            Self::Insert { .. } => "plan_insert",
            Self::Delete { .. } => "plan_delete",
            Self::Move { .. } => "plan_move",
        }
    }

    /// The plan with this edit applied.
    pub(crate) fn apply(&self, p: &Plan) -> Result<Plan, PlanEditError> {
        let mut s = p.subgoals.clone();
        match self {
            Self::Reword { index, text } => {
                let i = self.index(p, *index)?;
                s[i].text = text.trim().to_owned();
            }
            Self::Insert { at, text } => {
                let at = *at;
                if at == 0 || at > s.len() + 1 {
                    return Err(PlanEditError::InsertOutside { at, len: s.len() });
                }
                let template = s[at.saturating_sub(2).min(s.len() - 1)].clone();
                s.insert(
                    at - 1,
                    Subgoal {
                        text: text.trim().to_owned(),
                        ..template
                    },
                );
            }
            Self::Delete { index } => {
                let i = self.index(p, *index)?;
                if s.len() == 1 {
                    return Err(PlanEditError::LastSubgoal);
                }
                s.remove(i);
            }
            Self::Move { index, by } => {
                let from = self.index(p, *index)?;
                let to = from as i64 + by;
                if to < 0 || to >= s.len() as i64 {
                    return Err(PlanEditError::CannotMove {
                        index: *index,
                        by: *by,
                    });
                }
                let item = s.remove(from);
                s.insert(to as usize, item);
            }
        }
        Plan::new(p.instruction.clone(), p.objects.clone(), s)
            .map_err(|e| PlanEditError::Invalid(e.to_string()))
    }

    /// The 0-based index of the 1-based subgoal `i`, if it exists.
    fn index(&self, p: &Plan, i: usize) -> Result<usize, PlanEditError> {
        if i == 0 || i > p.subgoals.len() {
            return Err(PlanEditError::NoSuchSubgoal {
                edit: self.name(),
                index: i,
                len: p.subgoals.len(),
            });
        }
        Ok(i - 1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plan() -> Plan {
        sadp_planner::plan_for_task(
            sadp_core::TaskId::PutRubbishInBin,
            "put the rubbish in the bin",
        )
        .unwrap_or_else(|e| panic!("{e}"))
    }

    #[test]
    fn refused_edits_say_why() {
        let p = plan();
        let n = p.subgoals.len();
        let err = |e: PlanEdit| e.apply(&p).err();
        assert_eq!(
            err(PlanEdit::Delete { index: 0 }),
            Some(PlanEditError::NoSuchSubgoal {
                edit: "plan_delete",
                index: 0,
                len: n
            })
        );
        assert_eq!(
            err(PlanEdit::Insert {
                at: n + 2,
                text: "x".into()
            })
            .map(|e| e.to_string()),
            Some(format!(
                "plan_insert: position {} is outside 1..={}",
                n + 2,
                n + 1
            ))
        );
        assert_eq!(
            err(PlanEdit::Move { index: 1, by: -1 }),
            Some(PlanEditError::CannotMove { index: 1, by: -1 })
        );
    }

    #[test]
    fn insert_copies_the_previous_subgoal_and_move_round_trips() {
        let p = plan();
        let q = PlanEdit::Insert {
            at: 2,
            text: " check ".into(),
        }
        .apply(&p)
        .unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(q.subgoals[1].text, "check");
        assert_eq!(q.subgoals[1].primitive, p.subgoals[0].primitive);
        let moved = PlanEdit::Move { index: 1, by: 2 }
            .apply(&p)
            .and_then(|m| PlanEdit::Move { index: 3, by: -2 }.apply(&m))
            .unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(moved, p);
    }
}
