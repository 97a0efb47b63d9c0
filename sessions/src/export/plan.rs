//! What an export will write, decided from the store before any file is touched: the episodes,
//! their label revisions, the distinct texts and their embeddings, and the row ranges.

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::path::Path;

use sadp_core::{FrameSource, LabelSet, PROPRIO_DIM, TextEncoder, farthest_point_sample_into};

use super::manifest::{
    EncoderInfo, MANIFEST_FORMAT, MANIFEST_VERSION, Manifest, ManifestEpisode, ManifestSegment,
    TensorInfo,
};
use super::safetensors::{Dtype, Layout, f32_bytes, i64_bytes};
use super::{DATASET_FILE, EXPORT_POINTS, ExportError, ExportProgress};
use crate::{
    EpisodeReader, EpisodeRecord, EpisodeStatus, LabelRevision, QueueEntry, QueueState,
    ReviewState, Store,
};

/// Frames per source name (`sadp.Frame.source`) of one episode.
pub(crate) type SourceCounts = BTreeMap<String, u32>;

/// The `source` tensor's value of a frame (docs/FORMATS.md).
fn source_code(source: FrameSource) -> u8 {
    match source {
        FrameSource::Policy => 0,
        FrameSource::Teleop => 1,
        FrameSource::Script => 2,
    }
}

struct PlannedEpisode {
    entry: QueueEntry,
    record: EpisodeRecord,
    revision: LabelRevision,
    task_text: usize,
    segment_texts: Vec<usize>,
    first_row: u64,
}

pub(crate) struct ExportPlan {
    episodes: Vec<PlannedEpisode>,
    texts: Vec<String>,
    embeddings: Vec<Vec<f32>>,
    encoder: EncoderInfo,
    n_frames: u64,
    created_at: String,
}

fn intern(texts: &mut Vec<String>, index: &mut HashMap<String, usize>, text: &str) -> usize {
    if let Some(&i) = index.get(text) {
        return i;
    }
    texts.push(text.to_string());
    index.insert(text.to_string(), texts.len() - 1);
    texts.len() - 1
}

impl ExportPlan {
    pub(crate) fn build(store: &Store, encoder: &dyn TextEncoder) -> Result<Self, ExportError> {
        let entries = store.queue_entries(Some(QueueState::Queued))?;
        if entries.is_empty() {
            return Err(ExportError::NothingQueued);
        }
        let mut texts = Vec::new();
        let mut index = HashMap::new();
        let mut episodes = Vec::new();
        let mut n_frames = 0u64;
        for entry in entries {
            let record = store.episode(entry.episode)?;
            let not_ready = |reason: String| ExportError::NotReady {
                entry: entry.id.0,
                episode: entry.episode.0,
                reason,
            };
            if record.review != ReviewState::Accepted {
                return Err(not_ready(format!(
                    "the episode is {}; only accepted episodes are exported (accept it, or fail the entry)",
                    record.review
                )));
            }
            let revision = store
                .latest_labels(entry.episode)?
                .ok_or_else(|| not_ready("the episode has no label revision".into()))?;
            if revision.labels.n_frames() != record.n_frames {
                return Err(not_ready(format!(
                    "label revision {} covers {} frames, the episode has {}",
                    revision.revision,
                    revision.labels.n_frames(),
                    record.n_frames
                )));
            }
            let task_text = intern(&mut texts, &mut index, &record.meta.instruction);
            let segment_texts = revision
                .labels
                .segments()
                .iter()
                .map(|s| intern(&mut texts, &mut index, &s.text))
                .collect();
            episodes.push(PlannedEpisode {
                first_row: n_frames,
                entry,
                task_text,
                segment_texts,
                revision,
                record,
            });
            n_frames += u64::from(episodes[episodes.len() - 1].record.n_frames);
        }
        let embeddings = embed(encoder, &texts)?;
        Ok(Self {
            episodes,
            texts,
            embeddings,
            encoder: EncoderInfo {
                id: encoder.id().to_string(),
                dim: encoder.dim(),
            },
            n_frames,
            created_at: crate::store::now_rfc3339(),
        })
    }

    pub(crate) fn entry_ids(&self) -> Vec<crate::QueueEntryId> {
        self.episodes.iter().map(|e| e.entry.id).collect()
    }

    fn tensors(&self) -> Vec<(&'static str, Dtype, Vec<usize>)> {
        let n = self.n_frames as usize;
        vec![
            ("episode", Dtype::I64, vec![n]),
            ("frame", Dtype::I64, vec![n]),
            ("task_id", Dtype::I64, vec![n]),
            ("subgoal_id", Dtype::I64, vec![n]),
            ("subgoal_pos", Dtype::I64, vec![n]),
            ("points", Dtype::F32, vec![n, EXPORT_POINTS, 3]),
            ("proprio", Dtype::F32, vec![n, PROPRIO_DIM]),
            ("action", Dtype::F32, vec![n, sadp_core::ACTION_DIM]),
            (
                "text_emb",
                Dtype::F32,
                vec![self.texts.len(), self.encoder.dim],
            ),
            ("continuation", Dtype::U8, vec![n]),
            ("source", Dtype::U8, vec![n]),
        ]
    }

    /// Streams every episode into `file` (a sized safetensors file).
    pub(crate) fn write_tensors(
        &self,
        file: &mut File,
        path: &Path,
        progress: &mut dyn FnMut(ExportProgress),
    ) -> Result<Vec<SourceCounts>, ExportError> {
        let io = |source| ExportError::Io {
            path: path.to_path_buf(),
            action: "cannot write",
            source,
        };
        let mut meta = BTreeMap::new();
        meta.insert("format".to_string(), MANIFEST_FORMAT.to_string());
        meta.insert("text_encoder".to_string(), self.encoder.id.clone());
        let layout = Layout::new(&self.tensors(), &meta);
        layout.start(file).map_err(io)?;
        let flat: Vec<f32> = self.embeddings.iter().flatten().copied().collect();
        let mut bytes = Vec::new();
        f32_bytes(&flat, &mut bytes);
        layout.write_rows(file, "text_emb", 0, &bytes).map_err(io)?;
        let mut rows = EpisodeRows::default();
        let mut sources = Vec::with_capacity(self.episodes.len());
        let mut done = 0u64;
        for (i, ep) in self.episodes.iter().enumerate() {
            rows.fill(i, ep)?;
            sources.push(rows.counts());
            rows.write(&layout, file, ep.first_row).map_err(io)?;
            done += u64::from(ep.record.n_frames);
            progress(ExportProgress {
                episodes_done: i + 1,
                n_episodes: self.episodes.len(),
                frames_done: done,
                n_frames: self.n_frames,
            });
        }
        Ok(sources)
    }

    /// The manifest of the written set; `sources` is what [`Self::write_tensors`] counted.
    pub(crate) fn manifest(
        &self,
        store: &Store,
        dataset_sha256: &str,
        sources: &[SourceCounts],
    ) -> Manifest {
        let tensors = self
            .tensors()
            .into_iter()
            .map(|(name, dtype, shape)| {
                (
                    name.to_string(),
                    TensorInfo {
                        dtype: dtype.name().into(),
                        shape,
                    },
                )
            })
            .collect();
        let episodes = self
            .episodes
            .iter()
            .enumerate()
            .zip(sources)
            .map(|((i, ep), counts)| ManifestEpisode {
                index: i,
                store_id: ep.record.id.0,
                queue_entry: ep.entry.id.0,
                file: ep.record.path.to_string_lossy().into_owned(),
                file_sha256: ep.record.sha256.clone(),
                label_revision: ep.revision.id.0,
                label_revision_number: ep.revision.revision,
                task: ep.record.meta.scene.clone(),
                instruction: ep.record.meta.instruction.clone(),
                task_text_id: ep.task_text,
                robot_kind: ep.record.meta.robot_kind.clone(),
                points_source: ep.record.meta.points_source.clone(),
                seed: Some(ep.record.meta.seed),
                objects: ep.record.meta.plan.objects.clone(),
                first_row: ep.first_row,
                last_row: ep.first_row + u64::from(ep.record.n_frames) - 1,
                n_frames: ep.record.n_frames,
                segments: ep
                    .revision
                    .labels
                    .segments()
                    .iter()
                    .zip(&ep.segment_texts)
                    .map(|(s, &t)| ManifestSegment {
                        text: s.text.clone(),
                        text_id: t,
                        first: s.first,
                        last: s.last,
                    })
                    .collect(),
                frames_by_source: counts.clone(),
            })
            .collect();
        Manifest {
            format: MANIFEST_FORMAT.into(),
            format_version: MANIFEST_VERSION,
            created_at: self.created_at.clone(),
            dataset_file: DATASET_FILE.into(),
            dataset_sha256: dataset_sha256.into(),
            text_encoder: self.encoder.clone(),
            texts: self.texts.clone(),
            n_frames: self.n_frames,
            n_points: EXPORT_POINTS,
            tensors,
            episodes,
            store: store.path().to_string_lossy().into_owned(),
        }
    }
}

fn embed(encoder: &dyn TextEncoder, texts: &[String]) -> Result<Vec<Vec<f32>>, ExportError> {
    let bad = |reason: String| ExportError::Encoder {
        id: encoder.id().to_string(),
        reason,
    };
    let refs: Vec<&str> = texts.iter().map(String::as_str).collect();
    let out = encoder.encode(&refs).map_err(|e| bad(e.to_string()))?;
    if out.len() != texts.len() {
        return Err(bad(format!(
            "{} embeddings for {} texts",
            out.len(),
            texts.len()
        )));
    }
    for (text, v) in texts.iter().zip(&out) {
        if v.len() != encoder.dim() {
            return Err(bad(format!(
                "embedding of {text:?} has {} values, the encoder says dim {}",
                v.len(),
                encoder.dim()
            )));
        }
        if v.iter().any(|x| !x.is_finite()) {
            return Err(bad(format!("embedding of {text:?} is not finite")));
        }
    }
    Ok(out)
}

/// One episode's rows, reused from episode to episode.
#[derive(Default)]
struct EpisodeRows {
    episode: Vec<i64>,
    frame: Vec<i64>,
    task_id: Vec<i64>,
    subgoal_id: Vec<i64>,
    subgoal_pos: Vec<i64>,
    points: Vec<f32>,
    proprio: Vec<f32>,
    action: Vec<f32>,
    continuation: Vec<u8>,
    source: Vec<FrameSource>,
    source_bytes: Vec<u8>,
    /// The episode's raw target points, one cloud per frame.
    raw: Vec<Vec<[f32; 3]>>,
    bytes: Vec<u8>,
}

impl EpisodeRows {
    fn fill(&mut self, index: usize, ep: &PlannedEpisode) -> Result<(), ExportError> {
        let path = &ep.record.path;
        let bad = |frame: u64, reason: String| ExportError::BadFrame {
            episode: ep.record.id.0,
            path: path.clone(),
            frame,
            reason,
        };
        let current = crate::sha256_file(path).map_err(|source| ExportError::Io {
            path: path.clone(),
            action: "cannot hash",
            source,
        })?;
        if current != ep.record.sha256 {
            return Err(ExportError::NotReady {
                entry: ep.entry.id.0,
                episode: ep.record.id.0,
                reason: format!(
                    "{} changed since it was registered (sha256 {current}, store has {})",
                    path.display(),
                    ep.record.sha256
                ),
            });
        }
        let reader = match ep.record.status {
            EpisodeStatus::Recorded => EpisodeReader::open(path)?,
            EpisodeStatus::Interrupted => EpisodeReader::open_or_recover(path)?,
        };
        for v in [
            &mut self.episode,
            &mut self.frame,
            &mut self.task_id,
            &mut self.subgoal_id,
            &mut self.subgoal_pos,
        ] {
            v.clear();
        }
        self.points.clear();
        self.source.clear();
        self.raw.clear();
        self.proprio.clear();
        self.action.clear();
        let labels: &LabelSet = &ep.revision.labels;
        self.continuation = labels.continuation();
        let n = u64::from(ep.record.n_frames);
        let mut count = 0u64;
        let mut failure = None;
        reader.for_each_step(|step| {
            if failure.is_some() {
                return Ok(());
            }
            let i = count;
            count += 1;
            if i >= n {
                failure = Some(bad(
                    i,
                    format!("the file holds more frames than the {n} registered"),
                ));
                return Ok(());
            }
            let Some(seg) = labels.segment_of(i as u32) else {
                failure = Some(bad(i, "no label segment covers the frame".into()));
                return Ok(());
            };
            self.proprio.extend_from_slice(&step.frame.proprio);
            self.action.extend_from_slice(&step.frame.action);
            self.episode.push(index as i64);
            self.frame.push(i64::from(step.frame.step));
            self.task_id.push(ep.task_text as i64);
            self.subgoal_id.push(ep.segment_texts[seg] as i64);
            self.subgoal_pos.push(seg as i64);
            self.source.push(step.frame.source);
            self.raw.push(step.target_points);
            Ok(())
        })?;
        if let Some(e) = failure {
            return Err(e);
        }
        sample_all(&self.raw, &mut self.points).map_err(|(i, reason)| bad(i as u64, reason))?;
        if count != n || self.proprio.len() != n as usize * PROPRIO_DIM {
            return Err(bad(
                count,
                format!("the file holds {count} frames, the store registered {n}"),
            ));
        }
        Ok(())
    }

    fn write(&mut self, layout: &Layout, file: &mut File, row: u64) -> std::io::Result<()> {
        for (name, values) in [
            ("episode", &self.episode),
            ("frame", &self.frame),
            ("task_id", &self.task_id),
            ("subgoal_id", &self.subgoal_id),
            ("subgoal_pos", &self.subgoal_pos),
        ] {
            i64_bytes(values, &mut self.bytes);
            layout.write_rows(file, name, row, &self.bytes)?;
        }
        for (name, values) in [
            ("points", &self.points),
            ("proprio", &self.proprio),
            ("action", &self.action),
        ] {
            f32_bytes(values, &mut self.bytes);
            layout.write_rows(file, name, row, &self.bytes)?;
        }
        layout.write_rows(file, "continuation", row, &self.continuation)?;
        self.source_bytes.clear();
        self.source_bytes
            .extend(self.source.iter().map(|&s| source_code(s)));
        layout.write_rows(file, "source", row, &self.source_bytes)
    }

    /// Frames per source of the episode last filled.
    fn counts(&self) -> SourceCounts {
        let mut counts = SourceCounts::new();
        for s in &self.source {
            *counts.entry(s.as_str().to_string()).or_default() += 1;
        }
        counts
    }
}

/// Farthest point sampling of every frame's cloud to [`EXPORT_POINTS`] into `points`
/// (`[frames, 512, 3]` row-major), spread over the available cores. FPS is most of an export's
/// time; each frame is sampled independently, so the result does not depend on the split.
fn sample_all(raw: &[Vec<[f32; 3]>], points: &mut Vec<f32>) -> Result<(), (usize, String)> {
    const ROW: usize = EXPORT_POINTS * 3;
    points.clear();
    points.resize(raw.len() * ROW, 0.0);
    if raw.is_empty() {
        return Ok(());
    }
    let threads = std::thread::available_parallelism()
        .map_or(1, std::num::NonZeroUsize::get)
        .min(raw.len());
    let per = raw.len().div_ceil(threads);
    std::thread::scope(|scope| {
        let handles: Vec<_> = raw
            .chunks(per)
            .zip(points.chunks_mut(per * ROW))
            .enumerate()
            .map(|(t, (frames, out))| {
                scope.spawn(move || {
                    let mut sampled = Vec::with_capacity(EXPORT_POINTS);
                    let mut scratch = Vec::new();
                    for (k, (cloud, row)) in frames.iter().zip(out.chunks_mut(ROW)).enumerate() {
                        farthest_point_sample_into(
                            cloud,
                            EXPORT_POINTS,
                            &mut sampled,
                            &mut scratch,
                        )
                        .map_err(|e| (t * per + k, e.to_string()))?;
                        for (dst, src) in row.chunks_exact_mut(3).zip(&sampled) {
                            dst.copy_from_slice(src);
                        }
                    }
                    Ok(())
                })
            })
            .collect();
        handles.into_iter().try_for_each(|h| {
            h.join()
                .unwrap_or_else(|_| Err((0, "the sampling thread panicked".into())))
        })
    })
}
