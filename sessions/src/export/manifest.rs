//! `manifest.json` of a training set (DESIGN.md §4.5 and the indexing contract in docs/FORMATS.md).

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

/// Format name written into every manifest.
pub const MANIFEST_FORMAT: &str = "sadp-training-set";
/// Version of the manifest and tensor layout.
pub const MANIFEST_VERSION: u32 = 1;

/// The text encoder that produced `text_emb`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct EncoderInfo {
    pub id: String,
    pub dim: usize,
}

/// One tensor's dtype and shape.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct TensorInfo {
    pub dtype: String,
    pub shape: Vec<usize>,
}

/// One labelled subgoal segment of an exported episode.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct ManifestSegment {
    pub text: String,
    /// Row of `text` in [`Manifest::texts`].
    pub text_id: usize,
    pub first: u32,
    pub last: u32,
}

/// One exported episode: where it came from and which rows it occupies.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct ManifestEpisode {
    /// Index of the episode in this manifest (the value of `episode[n]`).
    pub index: usize,
    /// Episode id in the store.
    pub store_id: i64,
    /// Queue entry the export took.
    pub queue_entry: i64,
    /// Episode file (absolute path) and its SHA-256.
    pub file: String,
    pub file_sha256: String,
    /// The label revision used (store id and its number within the episode).
    pub label_revision: i64,
    pub label_revision_number: u32,
    /// Task name (the scene) and instruction.
    pub task: String,
    pub instruction: String,
    /// Row of the instruction in [`Manifest::texts`] (the value of `task_id[n]`).
    pub task_text_id: usize,
    pub robot_kind: String,
    /// Where the episode's target points came from (`sadp.episode` `points_source`: `truth`,
    /// `camera`, `camera:ideal`, `none`); absent for episodes recorded before 2026-12-22.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub points_source: Option<String>,
    /// The episode's scene seed (`sadp.episode` `seed`; with `task` it names the scene it was
    /// recorded on; absent in manifests exported before 2026-12-21 noon).
    #[serde(default)]
    pub seed: Option<u64>,
    /// The plan's objects: whose points the episode's `points` rows hold (absent in manifests
    /// exported before 2026-12-21).
    #[serde(default)]
    pub objects: Vec<String>,
    /// First and last row of the episode in the tensors (inclusive).
    pub first_row: u64,
    pub last_row: u64,
    pub n_frames: u32,
    pub segments: Vec<ManifestSegment>,
    /// Frames per `sadp.Frame.source` (`policy`, `teleop`, `script`; a source with no frame is
    /// left out). An episode with both policy and teleop frames is a correction: the operator
    /// took over a rollout (absent in manifests exported before 2026-12-22).
    #[serde(default)]
    pub frames_by_source: BTreeMap<String, u32>,
}

impl ManifestEpisode {
    /// Whether the operator took over a policy rollout in this episode.
    pub fn corrected(&self) -> bool {
        let has = |s: &str| self.frames_by_source.get(s).is_some_and(|&n| n > 0);
        has("policy") && has("teleop")
    }
}

/// The manifest of a training set.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    pub format: String,
    pub format_version: u32,
    /// Export time, RFC 3339 UTC.
    pub created_at: String,
    /// File name of the tensors (in the same folder) and its SHA-256 (the dataset hash).
    pub dataset_file: String,
    pub dataset_sha256: String,
    pub text_encoder: EncoderInfo,
    /// Distinct task instructions and subgoal texts; `text_emb[i]` embeds `texts[i]`.
    pub texts: Vec<String>,
    pub n_frames: u64,
    /// Number of points per frame in `points`.
    pub n_points: usize,
    pub tensors: BTreeMap<String, TensorInfo>,
    pub episodes: Vec<ManifestEpisode>,
    /// The store the export came from.
    pub store: String,
}
