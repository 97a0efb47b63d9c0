//! The SADP variant a bundle implements (paper Table IV ablations; `policy.json` `variant`).

use serde::Serialize;

/// Which network a bundle holds; decides the encoder's subgoal input and whether it has a head.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
#[non_exhaustive]
pub enum Variant {
    /// Full SADP: subgoal text in the action branch and the continuation head.
    Sadp,
    /// No subgoal input, no head (the TARAD-like baseline).
    TaskOnly,
    /// Subgoal text only in the head (w/o SG-Action).
    NoSgAction,
    /// Subgoal ordinal instead of its text (SG-Index).
    SgIndex,
    /// Subgoal text in the action branch, no head (oracle switching).
    SgActionOnly,
}

/// What the encoder graph takes for the subgoal.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SubgoalInput {
    /// `subgoal_emb` [B,E].
    Text,
    /// `subgoal_pos` [B] (int64 ordinal).
    Index,
    /// Nothing.
    None,
}

impl Variant {
    /// The names `policy.json` uses.
    pub const NAMES: [&'static str; 5] = [
        "sadp",
        "task_only",
        "no_sg_action",
        "sg_index",
        "sg_action_only",
    ];

    /// Parses a `policy.json` variant name.
    pub fn parse(s: &str) -> Option<Self> {
        Some(match s {
            "sadp" => Self::Sadp,
            "task_only" => Self::TaskOnly,
            "no_sg_action" => Self::NoSgAction,
            "sg_index" => Self::SgIndex,
            "sg_action_only" => Self::SgActionOnly,
            _ => return None,
        })
    }

    /// The `policy.json` name.
    pub fn name(self) -> &'static str {
        match self {
            Self::Sadp => "sadp",
            Self::TaskOnly => "task_only",
            Self::NoSgAction => "no_sg_action",
            Self::SgIndex => "sg_index",
            Self::SgActionOnly => "sg_action_only",
        }
    }

    /// Whether the bundle predicts the continuation score p_t.
    pub fn has_head(self) -> bool {
        matches!(self, Self::Sadp | Self::NoSgAction | Self::SgIndex)
    }

    /// The subgoal input of the encoder graph.
    pub fn subgoal_input(self) -> SubgoalInput {
        match self {
            Self::TaskOnly => SubgoalInput::None,
            Self::SgIndex => SubgoalInput::Index,
            _ => SubgoalInput::Text,
        }
    }
}

impl std::fmt::Display for Variant {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_heads_match_the_paper() {
        for n in Variant::NAMES {
            assert_eq!(Variant::parse(n).unwrap().name(), n);
        }
        assert!(Variant::parse("tarad").is_none());
        assert!(!Variant::TaskOnly.has_head());
        assert!(!Variant::SgActionOnly.has_head());
        assert!(Variant::SgIndex.has_head());
        assert_eq!(Variant::SgIndex.subgoal_input(), SubgoalInput::Index);
        assert_eq!(Variant::TaskOnly.subgoal_input(), SubgoalInput::None);
    }
}
