//! One episode of `sadp-lerobot read`'s intermediate (episodes.json + episode-NNNNNN.safetensors,
//! lerobot/sadp_lerobot/read.py) as sadp's episode: its plan, labels and metadata mapped, its
//! frames written as an MCAP episode file and registered in the store (docs/FORMATS.md,
//! "LeRobot export and import").

use std::path::Path;

use anyhow::{Context, Result, anyhow, bail};
use sadp_core::{
    EpisodeMeta, Frame, FrameSource, LabelSet, Plan, Pose, Primitive, RECORDER_VERSION, RgbImage,
    Segment, Subgoal, TaskId,
};
use sadp_sessions::{EpisodeWriter, EventLevel, StepRecord, Store};
use serde::Deserialize;

/// Who wrote the label revisions of imported episodes.
const AUTHOR: &str = "lerobot-import";

/// episodes.json.
#[derive(Debug, Deserialize)]
pub(crate) struct ReadSummary {
    pub(crate) format: String,
    pub(crate) robot_type: Option<String>,
    #[serde(default)]
    pub(crate) warnings: Vec<String>,
    pub(crate) episodes: Vec<ReadEpisodeJson>,
}

/// One episode of episodes.json.
#[derive(Debug, Deserialize)]
pub(crate) struct ReadEpisodeJson {
    index: usize,
    task: String,
    n_frames: usize,
    file: String,
    segments: Option<Vec<Segment>>,
    sadp: Option<SadpEpisode>,
}

/// What meta/sadp.json kept of an episode sadp exported.
#[derive(Debug, Default, Deserialize)]
struct SadpEpisode {
    task: Option<String>,
    seed: Option<u64>,
    robot_kind: Option<String>,
    points_source: Option<String>,
    #[serde(default)]
    objects: Vec<String>,
    plan: Option<serde_json::Value>,
}

/// An episode ready to write: every value checked.
pub(crate) struct ReadEpisode {
    pub(crate) index: usize,
    meta: EpisodeMeta,
    labels: Option<LabelSet>,
    /// Per frame: the index of its subgoal in the plan.
    subgoal: Vec<u32>,
    t: Vec<f64>,
    proprio: Vec<[f32; 20]>,
    action: Vec<[f32; 8]>,
    points: Vec<Vec<[f32; 3]>>,
    source: Vec<FrameSource>,
    /// The frame's camera image (`observation.images.rgb`), when the dataset has one.
    rgb: Vec<Option<RgbImage>>,
}

/// What writing one episode did.
pub(crate) struct Written {
    pub(crate) labelled: bool,
}

fn tensor<'a>(
    st: &'a safetensors::SafeTensors<'a>,
    name: &str,
    dtype: safetensors::Dtype,
) -> Result<(Vec<usize>, &'a [u8])> {
    let t = st
        .tensor(name)
        .map_err(|e| anyhow!("no tensor `{name}` ({e})"))?;
    if t.dtype() != dtype {
        bail!("tensor `{name}` is {:?}, expected {dtype:?}", t.dtype());
    }
    Ok((t.shape().to_vec(), t.data()))
}

fn f32s(bytes: &[u8]) -> Vec<f32> {
    bytes
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect()
}

fn rows<const N: usize>(
    name: &str,
    shape: &[usize],
    bytes: &[u8],
    n: usize,
) -> Result<Vec<[f32; N]>> {
    if shape != [n, N] {
        bail!("tensor `{name}` has shape {shape:?}, expected [{n}, {N}]");
    }
    Ok(f32s(bytes)
        .chunks_exact(N)
        .map(|c| {
            let mut row = [0.0; N];
            row.copy_from_slice(c);
            row
        })
        .collect())
}

impl ReadEpisode {
    /// Loads and checks one episode of `work` (its tensors, plan and labels).
    pub(crate) fn load(
        work: &Path,
        ep: &ReadEpisodeJson,
        summary: &ReadSummary,
        task: Option<TaskId>,
    ) -> Result<Self> {
        if summary.format != "sadp-lerobot-read" {
            bail!(
                "episodes.json: format {:?}, expected sadp-lerobot-read",
                summary.format
            );
        }
        let path = work.join(&ep.file);
        let what = || format!("episode {} ({})", ep.index, path.display());
        let bytes = std::fs::read(&path).with_context(what)?;
        let st = safetensors::SafeTensors::deserialize(&bytes)
            .map_err(|e| anyhow!("not safetensors ({e})"))
            .with_context(what)?;
        let n = ep.n_frames;
        let (shape, data) = tensor(&st, "proprio", safetensors::Dtype::F32).with_context(what)?;
        let proprio = rows::<20>("proprio", &shape, data, n).with_context(what)?;
        let (shape, data) = tensor(&st, "action", safetensors::Dtype::F32).with_context(what)?;
        let action = rows::<8>("action", &shape, data, n).with_context(what)?;
        let (shape, data) = tensor(&st, "t", safetensors::Dtype::F64).with_context(what)?;
        if shape != [n] {
            bail!("{}: tensor `t` has shape {shape:?}, expected [{n}]", what());
        }
        let t = data
            .chunks_exact(8)
            .map(|c| f64::from_le_bytes(c.try_into().unwrap_or([0; 8])))
            .collect();
        let (shape, data) = tensor(&st, "source", safetensors::Dtype::U8).with_context(what)?;
        if shape != [n] {
            bail!(
                "{}: tensor `source` has shape {shape:?}, expected [{n}]",
                what()
            );
        }
        let source = data
            .iter()
            .map(|s| match s {
                0 => FrameSource::Policy,
                1 => FrameSource::Teleop,
                _ => FrameSource::Script,
            })
            .collect();
        let points = match st.tensor("points") {
            Ok(_) => {
                let (shape, data) =
                    tensor(&st, "points", safetensors::Dtype::F32).with_context(what)?;
                if shape.len() != 3 || shape[0] != n || shape[2] != 3 {
                    bail!(
                        "{}: tensor `points` has shape {shape:?}, expected [{n}, P, 3]",
                        what()
                    );
                }
                let per = shape[1] * 3 * 4;
                data.chunks_exact(per.max(1))
                    .map(|frame| rows::<3>("points", &[shape[1], 3], frame, shape[1]))
                    .collect::<Result<_>>()?
            }
            Err(_) => vec![Vec::new(); n],
        };
        let rgb = match st.tensor("rgb") {
            Ok(_) => {
                let (shape, data) =
                    tensor(&st, "rgb", safetensors::Dtype::U8).with_context(what)?;
                if shape.len() != 4 || shape[0] != n || shape[3] != 3 {
                    bail!(
                        "{}: tensor `rgb` has shape {shape:?}, expected [{n}, H, W, 3]",
                        what()
                    );
                }
                let (height, width) = (shape[1], shape[2]);
                data.chunks_exact((height * width * 3).max(1))
                    .map(|pixels| {
                        Some(RgbImage {
                            width: width as u32,
                            height: height as u32,
                            data: pixels.to_vec(),
                        })
                    })
                    .collect()
            }
            Err(_) => vec![None; n],
        };
        if n == 0 {
            bail!("episode {}: no frames", ep.index);
        }
        let sadp = ep.sadp.as_ref();
        let defaults = SadpEpisode::default();
        let sadp_or = sadp.unwrap_or(&defaults);
        let scene = match task {
            Some(task) => task.name().to_owned(),
            None => sadp_or.task.clone().unwrap_or_else(|| "lerobot".into()),
        };
        let (plan, subgoal) = plan_and_subgoals(ep, sadp_or, task, n)?;
        let labels = match &ep.segments {
            Some(segments) => Some(
                LabelSet::new(n as u32, segments.clone())
                    .map_err(|e| anyhow!("episode {}: subgoal columns: {e}", ep.index))?,
            ),
            None => None,
        };
        let has_points = points.iter().any(|p: &Vec<[f32; 3]>| !p.is_empty());
        let meta = EpisodeMeta {
            instruction: ep.task.clone(),
            plan,
            robot_kind: sadp_or
                .robot_kind
                .clone()
                .or_else(|| summary.robot_type.clone())
                .unwrap_or_else(|| "lerobot".into()),
            points_source: Some(if has_points {
                sadp_or
                    .points_source
                    .clone()
                    .unwrap_or_else(|| "lerobot".into())
            } else {
                "none".into()
            }),
            scene,
            seed: sadp_or.seed.unwrap_or(0),
            policy: None,
            recorder_version: RECORDER_VERSION.into(),
            success: None,
            start_time: crate::time::rfc3339_now(),
        };
        Ok(Self {
            index: ep.index,
            meta,
            labels,
            subgoal,
            t,
            proprio,
            action,
            points,
            source,
            rgb,
        })
    }

    pub(crate) fn n_frames(&self) -> usize {
        self.proprio.len()
    }
}

/// The episode's plan — the one sadp recorded (meta/sadp.json) when every labelled subgoal is in
/// it, else one built from the labels (each distinct subgoal text, in order; objects of `--task`'s
/// scene, else those recorded, else `scene`; primitive `approach` on the first object: only the
/// texts are used, an imported plan is never executed) — and each frame's subgoal index in it.
fn plan_and_subgoals(
    ep: &ReadEpisodeJson,
    sadp: &SadpEpisode,
    task: Option<TaskId>,
    n: usize,
) -> Result<(Plan, Vec<u32>)> {
    let segments: Vec<Segment> = ep
        .segments
        .clone()
        .unwrap_or_else(|| vec![Segment::new(ep.task.clone(), 0, n.saturating_sub(1) as u32)]);
    let recorded = sadp
        .plan
        .as_ref()
        .and_then(|v| Plan::from_json(&v.to_string()).ok())
        .filter(|p| p.instruction == ep.task);
    if let Some(plan) = recorded
        && let Some(index) = subgoal_indices(&plan, &segments, n)
    {
        return Ok((plan, index));
    }
    let objects: Vec<String> = match task {
        Some(task) => task
            .scene_objects()
            .iter()
            .map(|s| (*s).to_owned())
            .collect(),
        None if !sadp.objects.is_empty() => sadp.objects.clone(),
        None => vec!["scene".into()],
    };
    let mut subgoals: Vec<Subgoal> = Vec::new();
    for s in &segments {
        if !subgoals.iter().any(|g| g.text == s.text) {
            subgoals.push(Subgoal {
                text: s.text.clone(),
                primitive: Primitive::Approach,
                target: objects[0].clone(),
            });
        }
    }
    let plan = Plan::new(ep.task.clone(), objects, subgoals)
        .map_err(|e| anyhow!("episode {}: its plan: {e}", ep.index))?;
    let index = subgoal_indices(&plan, &segments, n).ok_or_else(|| {
        anyhow!(
            "episode {}: subgoal segments do not cover its frames",
            ep.index
        )
    })?;
    Ok((plan, index))
}

/// Each frame's subgoal: the first plan subgoal at or after the previous segment's with the
/// segment's text; None when a text is not in the plan (in order) or the segments leave a frame out.
fn subgoal_indices(plan: &Plan, segments: &[Segment], n: usize) -> Option<Vec<u32>> {
    let mut index = vec![u32::MAX; n];
    let mut at = 0;
    for s in segments {
        at += plan.subgoals[at..].iter().position(|g| g.text == s.text)?;
        for frame in index.get_mut(s.first as usize..=s.last as usize)? {
            *frame = at as u32;
        }
    }
    index.iter().all(|&i| i != u32::MAX).then_some(index)
}

/// Writes `ep` as an episode file in the store's episodes folder (named after `dataset`) and
/// registers it, with its labels when it has them.
pub(crate) fn write_episode(
    store: &Store,
    ep: &ReadEpisode,
    dataset: &str,
    source: &str,
) -> Result<Written> {
    let stamp = ep.meta.start_time.replace([':', '-', '.'], "");
    let path = store
        .episodes_dir()
        .join(format!("{stamp}-lerobot-{dataset}-ep{:06}.mcap", ep.index));
    let mut writer = EpisodeWriter::create(&path, &ep.meta)?;
    writer.write_event(
        ep.t[0],
        EventLevel::Info,
        &format!("imported from {source}"),
    )?;
    let mut active = u32::MAX;
    for i in 0..ep.n_frames() {
        let p = &ep.proprio[i];
        if ep.subgoal[i] != active {
            active = ep.subgoal[i];
            let text = &ep.meta.plan.subgoals[active as usize].text;
            writer.write_event(
                ep.t[i],
                EventLevel::Info,
                &format!("subgoal {active}: {text}"),
            )?;
        }
        let tcp = Pose {
            position: [p[12], p[13], p[14]].map(f64::from),
            orientation: [p[15], p[16], p[17], p[18]].map(f64::from),
        };
        writer.write_step(&StepRecord {
            frame: Frame {
                step: i as u32,
                t: ep.t[i],
                proprio: p.to_vec(),
                action: ep.action[i],
                subgoal_index: ep.subgoal[i],
                p_t: None,
                source: ep.source[i],
            },
            target_points: ep.points[i].clone(),
            tcp,
            rgb: ep.rgb[i].clone(),
        })?;
    }
    let finished = writer.finish(None)?;
    match &ep.labels {
        Some(labels) => {
            crate::workers::store::register_labelled(
                store,
                &finished.path,
                labels,
                AUTHOR,
                &format!("subgoal columns of {source}"),
            )?;
        }
        None => {
            store
                .register_episode(&finished.path)
                .with_context(|| format!("registering {}", finished.path.display()))?;
        }
    }
    Ok(Written {
        labelled: ep.labels.is_some(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn episode(segments: Option<Vec<Segment>>, plan: Option<serde_json::Value>) -> ReadEpisodeJson {
        ReadEpisodeJson {
            index: 3,
            task: "open the drawer".into(),
            n_frames: 5,
            file: "episode-000003.safetensors".into(),
            segments,
            sadp: Some(SadpEpisode {
                plan,
                ..SadpEpisode::default()
            }),
        }
    }

    #[test]
    fn a_recorded_plan_is_kept_and_a_foreign_one_is_built_from_the_labels() -> Result<()> {
        let segments = vec![
            Segment::new("grasp the drawer handle", 0, 2),
            Segment::new("pull the drawer open", 3, 4),
        ];
        let plan = serde_json::json!({
            "instruction": "open the drawer",
            "objects": ["drawer", "handle"],
            "subgoals": [
                {"text": "grasp the drawer handle", "primitive": "grasp", "target": "handle"},
                {"text": "pull the drawer open", "primitive": "pull", "target": "drawer"},
            ]
        });
        let ep = episode(Some(segments.clone()), Some(plan));
        let (kept, index) = plan_and_subgoals(&ep, ep.sadp.as_ref().unwrap(), None, 5)?;
        assert_eq!(kept.subgoals[1].primitive, Primitive::Pull);
        assert_eq!(index, [0, 0, 0, 1, 1]);
        // No recorded plan: one subgoal per distinct text, on the --task scene's objects.
        let ep = episode(Some(segments), None);
        let (built, index) =
            plan_and_subgoals(&ep, ep.sadp.as_ref().unwrap(), Some(TaskId::OpenDrawer), 5)?;
        assert_eq!(built.subgoals.len(), 2);
        assert_eq!(built.objects, TaskId::OpenDrawer.scene_objects());
        assert_eq!(index, [0, 0, 0, 1, 1]);
        // No subgoal columns: the instruction is the one subgoal.
        let ep = episode(None, None);
        let (built, index) = plan_and_subgoals(&ep, ep.sadp.as_ref().unwrap(), None, 5)?;
        assert_eq!(built.subgoals[0].text, "open the drawer");
        assert_eq!(built.objects, ["scene"]);
        assert_eq!(index, [0; 5]);
        Ok(())
    }
}
