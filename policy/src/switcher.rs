//! The subgoal switcher (paper §III-C): advance the active subgoal when the predicted continuation
//! score drops below tau, or when an oracle (a simulator predicate, the operator) says the
//! subgoal is done; the operator can force a switch or hold the current subgoal. After the last
//! subgoal the episode is finished. Every change is an event for the recorder (`/sadp/events`).

use serde::Serialize;

/// Who decides when a subgoal is done.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(rename_all = "snake_case", tag = "mode")]
#[non_exhaustive]
pub enum SwitchMode {
    /// Advance when `p_t < tau` (SADP).
    Predicted { tau: f32 },
    /// Advance when the oracle (predicate or operator) says the subgoal is complete.
    Oracle,
}

impl SwitchMode {
    /// Predicted switching for variants with a continuation head, oracle switching otherwise.
    pub fn for_variant(variant: crate::Variant, tau: f32) -> Self {
        if variant.has_head() {
            Self::Predicted { tau }
        } else {
            Self::Oracle
        }
    }
}

/// Why the subgoal changed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum SwitchReason {
    /// The continuation score fell below tau.
    Predicted,
    /// The oracle predicate said the subgoal is complete.
    Oracle,
    /// The operator forced the switch.
    Operator,
}

/// What the recorder logs to `/sadp/events` (and the TUI shows).
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(rename_all = "snake_case", tag = "event")]
#[non_exhaustive]
pub enum SwitchEvent {
    /// The active subgoal moved from `from` to `to`.
    Advanced {
        step: u64,
        from: usize,
        to: usize,
        reason: SwitchReason,
        p_t: Option<f32>,
    },
    /// The last subgoal ended: the episode is finished.
    Finished {
        step: u64,
        last: usize,
        reason: SwitchReason,
        p_t: Option<f32>,
    },
    /// The operator started or ended holding the current subgoal.
    Hold { step: u64, subgoal: usize, on: bool },
}

impl SwitchEvent {
    /// One human-readable line (the `foxglove.Log` message).
    pub fn message(&self) -> String {
        match self {
            Self::Advanced {
                from,
                to,
                reason,
                p_t,
                ..
            } => format!(
                "subgoal {from} -> {to} ({}{})",
                reason_name(*reason),
                p_t.map(|p| format!(", p_t {p:.3}")).unwrap_or_default()
            ),
            Self::Finished {
                last, reason, p_t, ..
            } => format!(
                "subgoal {last} done: finished ({}{})",
                reason_name(*reason),
                p_t.map(|p| format!(", p_t {p:.3}")).unwrap_or_default()
            ),
            Self::Hold { subgoal, on, .. } => {
                format!(
                    "operator {} subgoal {subgoal}",
                    if *on { "holds" } else { "releases" }
                )
            }
        }
    }
}

fn reason_name(r: SwitchReason) -> &'static str {
    match r {
        SwitchReason::Predicted => "predicted",
        SwitchReason::Oracle => "oracle",
        SwitchReason::Operator => "operator",
    }
}

/// The active-subgoal state machine over a plan of `n` subgoals.
#[derive(Debug, Clone)]
pub struct SubgoalSwitcher {
    n: usize,
    active: usize,
    mode: SwitchMode,
    hold: bool,
    force: bool,
    finished: bool,
    step: u64,
}

impl SubgoalSwitcher {
    /// Starts at subgoal 0 of `n_subgoals` (a plan with none is finished at once).
    pub fn new(n_subgoals: usize, mode: SwitchMode) -> Self {
        Self {
            n: n_subgoals,
            active: 0,
            mode,
            hold: false,
            force: false,
            finished: n_subgoals == 0,
            step: 0,
        }
    }

    /// Index of the active subgoal.
    pub fn active(&self) -> usize {
        self.active
    }

    /// Whether the last subgoal has ended.
    pub fn is_finished(&self) -> bool {
        self.finished
    }

    /// Whether the operator holds the current subgoal.
    pub fn is_held(&self) -> bool {
        self.hold
    }

    /// The switching mode.
    pub fn mode(&self) -> SwitchMode {
        self.mode
    }

    /// Operator: switch at the next [`SubgoalSwitcher::update`], whatever p_t or a hold say.
    pub fn force_switch(&mut self) {
        if !self.finished {
            self.force = true;
        }
    }

    /// Operator: hold (or release) the current subgoal; predicted and oracle switches wait.
    pub fn set_hold(&mut self, on: bool) -> Option<SwitchEvent> {
        if self.hold == on || self.finished {
            return None;
        }
        self.hold = on;
        Some(SwitchEvent::Hold {
            step: self.step,
            subgoal: self.active,
            on,
        })
    }

    /// Called once per control step after the policy ran: `p_t` is the predicted continuation
    /// score (None for variants without a head), `oracle_done` the oracle's verdict on the active
    /// subgoal. Returns the event when the subgoal changed or the episode finished.
    pub fn update(&mut self, p_t: Option<f32>, oracle_done: bool) -> Option<SwitchEvent> {
        let step = self.step;
        self.step += 1;
        if self.finished {
            return None;
        }
        let reason = if std::mem::take(&mut self.force) {
            SwitchReason::Operator
        } else if self.hold {
            return None;
        } else {
            match self.mode {
                SwitchMode::Predicted { tau } if p_t.is_some_and(|p| p < tau) => {
                    SwitchReason::Predicted
                }
                SwitchMode::Oracle if oracle_done => SwitchReason::Oracle,
                _ => return None,
            }
        };
        self.hold = false;
        if self.active + 1 >= self.n {
            self.finished = true;
            return Some(SwitchEvent::Finished {
                step,
                last: self.active,
                reason,
                p_t,
            });
        }
        let from = self.active;
        self.active += 1;
        Some(SwitchEvent::Advanced {
            step,
            from,
            to: self.active,
            reason,
            p_t,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn predicted_switching_advances_below_tau_and_finishes_after_last() {
        let mut s = SubgoalSwitcher::new(2, SwitchMode::Predicted { tau: 0.2 });
        assert_eq!(
            s.update(Some(0.9), true),
            None,
            "the oracle is ignored in predicted mode"
        );
        assert_eq!(
            s.update(Some(0.2), false),
            None,
            "p_t == tau does not switch"
        );
        let e = s.update(Some(0.1), false).unwrap();
        assert_eq!(
            e,
            SwitchEvent::Advanced {
                step: 2,
                from: 0,
                to: 1,
                reason: SwitchReason::Predicted,
                p_t: Some(0.1)
            }
        );
        assert_eq!(s.active(), 1);
        assert!(e.message().contains("0 -> 1"));
        assert!(matches!(
            s.update(Some(0.05), false),
            Some(SwitchEvent::Finished { last: 1, .. })
        ));
        assert!(s.is_finished());
        assert_eq!(s.update(Some(0.0), true), None);
        assert_eq!(s.update(None, false), None);
    }

    #[test]
    fn oracle_mode_and_headless_variants() {
        let mut s = SubgoalSwitcher::new(
            3,
            SwitchMode::for_variant(crate::Variant::SgActionOnly, 0.2),
        );
        assert_eq!(s.mode(), SwitchMode::Oracle);
        assert_eq!(s.update(Some(0.0), false), None);
        assert!(matches!(
            s.update(None, true),
            Some(SwitchEvent::Advanced {
                reason: SwitchReason::Oracle,
                ..
            })
        ));
        let mut p = SubgoalSwitcher::new(3, SwitchMode::for_variant(crate::Variant::Sadp, 0.2));
        assert_eq!(p.update(None, false), None, "no score, no predicted switch");
    }

    #[test]
    fn operator_hold_blocks_and_force_overrides() {
        let mut s = SubgoalSwitcher::new(3, SwitchMode::Predicted { tau: 0.2 });
        assert!(matches!(
            s.set_hold(true),
            Some(SwitchEvent::Hold {
                on: true,
                subgoal: 0,
                ..
            })
        ));
        assert_eq!(s.set_hold(true), None, "no duplicate event");
        assert_eq!(s.update(Some(0.01), false), None, "held");
        s.force_switch();
        let e = s.update(Some(0.99), false).unwrap();
        assert!(matches!(
            e,
            SwitchEvent::Advanced {
                reason: SwitchReason::Operator,
                to: 1,
                ..
            }
        ));
        assert!(!s.is_held(), "a switch ends the hold");
        s.force_switch();
        s.update(None, false);
        s.force_switch();
        assert!(matches!(
            s.update(None, false),
            Some(SwitchEvent::Finished {
                reason: SwitchReason::Operator,
                last: 2,
                ..
            })
        ));
    }
}
