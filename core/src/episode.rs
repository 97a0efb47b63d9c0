//! Episode metadata (the `sadp.episode` MCAP metadata record, DESIGN.md §4.3).

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::{CoreError, Plan};

/// Version string written by this recorder into every episode file.
pub const RECORDER_VERSION: &str = concat!("sadp-recorder ", env!("CARGO_PKG_VERSION"));

/// The policy bundle that drove a rollout.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct PolicyRef {
    pub id: String,
    /// SHA-256 (hex) of the bundle's files.
    pub hash: String,
}

/// Everything about an episode except its frames and its labels.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpisodeMeta {
    pub instruction: String,
    pub plan: Plan,
    /// `sim`, `ur5e`, … (names the proprio layout).
    pub robot_kind: String,
    /// Where the target points came from (`Robot::points_source`: `truth`, `camera`,
    /// `camera:ideal`, `none`); `None` in files recorded before 2026-12-22, which had no camera
    /// on the simulator (their simulator points are `truth`).
    #[serde(default)]
    pub points_source: Option<String>,
    /// Scene name (a task id for the simulator).
    pub scene: String,
    pub seed: u64,
    pub policy: Option<PolicyRef>,
    pub recorder_version: String,
    /// Success as judged (simulator predicate, operator or VLM); `None` if not judged.
    pub success: Option<bool>,
    /// Start time, RFC 3339 UTC.
    pub start_time: String,
}

impl EpisodeMeta {
    /// The metadata record as string pairs (MCAP metadata is `map<string, string>`).
    pub fn to_metadata(&self) -> BTreeMap<String, String> {
        let mut m = BTreeMap::new();
        m.insert("instruction".into(), self.instruction.clone());
        m.insert(
            "plan".into(),
            serde_json::to_string(&self.plan).unwrap_or_default(),
        );
        m.insert("robot_kind".into(), self.robot_kind.clone());
        if let Some(p) = &self.points_source {
            m.insert("points_source".into(), p.clone());
        }
        m.insert("scene".into(), self.scene.clone());
        m.insert("seed".into(), self.seed.to_string());
        if let Some(p) = &self.policy {
            m.insert("policy_id".into(), p.id.clone());
            m.insert("policy_hash".into(), p.hash.clone());
        }
        m.insert("recorder_version".into(), self.recorder_version.clone());
        m.insert(
            "success".into(),
            match self.success {
                Some(true) => "true",
                Some(false) => "false",
                None => "unknown",
            }
            .into(),
        );
        m.insert("start_time".into(), self.start_time.clone());
        m
    }

    /// Parses the metadata record; errors name the missing or malformed key.
    pub fn from_metadata(m: &BTreeMap<String, String>) -> Result<Self, CoreError> {
        let get = |k: &str| {
            m.get(k).cloned().ok_or_else(|| {
                CoreError::field(format!("sadp.episode.{k}"), "<missing>", "required key")
            })
        };
        let plan_json = get("plan")?;
        let plan = Plan::from_json(&plan_json)?;
        let seed_text = get("seed")?;
        let seed = seed_text.parse().map_err(|_| {
            CoreError::field(
                "sadp.episode.seed",
                &seed_text,
                "must be an unsigned integer",
            )
        })?;
        let success = match get("success")?.as_str() {
            "true" => Some(true),
            "false" => Some(false),
            "unknown" => None,
            other => {
                return Err(CoreError::field(
                    "sadp.episode.success",
                    other,
                    "must be true, false or unknown",
                ));
            }
        };
        let policy = match (m.get("policy_id"), m.get("policy_hash")) {
            (Some(id), Some(hash)) => Some(PolicyRef {
                id: id.clone(),
                hash: hash.clone(),
            }),
            _ => None,
        };
        Ok(Self {
            instruction: get("instruction")?,
            plan,
            robot_kind: get("robot_kind")?,
            points_source: m.get("points_source").cloned(),
            scene: get("scene")?,
            seed,
            policy,
            recorder_version: get("recorder_version")?,
            success,
            start_time: get("start_time")?,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Primitive, Subgoal};

    #[test]
    fn metadata_round_trips() {
        let plan = Plan::new(
            "open the drawer",
            vec!["drawer".into()],
            vec![Subgoal {
                text: "pull the drawer open".into(),
                primitive: Primitive::Pull,
                target: "drawer".into(),
            }],
        )
        .unwrap();
        let meta = EpisodeMeta {
            instruction: plan.instruction.clone(),
            plan,
            robot_kind: "sim".into(),
            points_source: Some("camera".into()),
            scene: "open_drawer".into(),
            seed: 7,
            policy: Some(PolicyRef {
                id: "default".into(),
                hash: "abc".into(),
            }),
            recorder_version: RECORDER_VERSION.into(),
            success: Some(true),
            start_time: "2026-12-13T00:00:00Z".into(),
        };
        assert_eq!(
            EpisodeMeta::from_metadata(&meta.to_metadata()).unwrap(),
            meta
        );
        // Files from before the field: no source recorded.
        let mut old = meta.to_metadata();
        old.remove("points_source");
        assert_eq!(
            EpisodeMeta::from_metadata(&old).unwrap().points_source,
            None
        );
        let mut broken = meta.to_metadata();
        broken.insert("seed".into(), "-1".into());
        let err = EpisodeMeta::from_metadata(&broken).unwrap_err().to_string();
        assert!(err.contains("sadp.episode.seed"), "{err}");
    }
}
