//! Deterministic episode fixtures shared by the tests, examples and benchmarks.
#![allow(dead_code, unreachable_pub, clippy::unwrap_used)]

use std::path::Path;

use sadp_core::{
    EpisodeMeta, Frame, FrameSource, Plan, Pose, Primitive, RECORDER_VERSION, RgbImage, Subgoal,
};
use sadp_sessions::{EpisodeWriter, EventLevel, FinishedEpisode, StepRecord, WriterOptions};

/// A small deterministic generator (SplitMix64), so fixtures need no RNG crate.
pub struct Gen(u64);

impl Gen {
    pub fn new(seed: u64) -> Self {
        Self(seed)
    }
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [-1, 1).
    pub fn f32(&mut self) -> f32 {
        (self.next_u64() >> 40) as f32 / (1u64 << 23) as f32 - 1.0
    }
}

pub fn plan(instruction: &str, texts: &[&str]) -> Plan {
    Plan::new(
        instruction,
        vec!["rubbish".into(), "bin".into()],
        texts
            .iter()
            .map(|t| Subgoal {
                text: (*t).into(),
                primitive: Primitive::Grasp,
                target: "rubbish".into(),
            })
            .collect(),
    )
    .unwrap()
}

pub fn meta(seed: u64) -> EpisodeMeta {
    let plan = plan(
        "put the rubbish in the bin",
        &[
            "grasp the rubbish",
            "lift the rubbish to a safe height",
            "move the rubbish above the bin",
            "release the rubbish into the bin",
        ],
    );
    EpisodeMeta {
        instruction: plan.instruction.clone(),
        plan,
        robot_kind: "sim".into(),
        points_source: Some("truth".into()),
        scene: "put_rubbish_in_bin".into(),
        seed,
        policy: None,
        recorder_version: RECORDER_VERSION.into(),
        success: None,
        start_time: "2026-12-13T00:00:00Z".into(),
    }
}

/// Step `i` of the episode with seed `seed`: every value derived from (seed, i).
pub fn step(seed: u64, i: u32, n_points: usize, with_rgb: bool) -> StepRecord {
    let mut g = Gen::new(seed.wrapping_mul(1_000_003).wrapping_add(u64::from(i)));
    let proprio: Vec<f32> = (0..20).map(|_| g.f32()).collect();
    let mut action = [0f32; 8];
    action.iter_mut().for_each(|a| *a = g.f32());
    let target_points = (0..n_points).map(|_| [g.f32(), g.f32(), g.f32()]).collect();
    let q = [g.f32() as f64, g.f32() as f64, g.f32() as f64, 1.0];
    let norm = q.iter().map(|v| v * v).sum::<f64>().sqrt();
    let tcp = Pose {
        position: [
            g.f32() as f64 * 0.5,
            g.f32() as f64 * 0.5,
            0.3 + g.f32() as f64 * 0.1,
        ],
        orientation: q.map(|v| v / norm),
    };
    let rgb = with_rgb.then(|| RgbImage {
        width: 8,
        height: 6,
        data: (0..8 * 6 * 3)
            .map(|_| (g.next_u64() & 0xff) as u8)
            .collect(),
    });
    StepRecord {
        frame: Frame {
            step: i,
            t: f64::from(i) * 0.1 + 1e-7 * f64::from(i % 7),
            proprio,
            action,
            subgoal_index: i * 4 / 200,
            p_t: (!i.is_multiple_of(3)).then(|| (g.next_u64() % 1000) as f32 / 1000.0),
            source: match i % 3 {
                0 => FrameSource::Policy,
                1 => FrameSource::Teleop,
                _ => FrameSource::Script,
            },
        },
        target_points,
        tcp,
        rgb,
    }
}

/// Writes a finished episode of `n` steps (RGB on every 10th step, events every 50 steps).
pub fn write_episode(path: &Path, seed: u64, n: u32, n_points: usize) -> FinishedEpisode {
    write_episode_with(path, seed, n, n_points, WriterOptions::default())
}

pub fn write_episode_with(
    path: &Path,
    seed: u64,
    n: u32,
    n_points: usize,
    options: WriterOptions,
) -> FinishedEpisode {
    let mut w = EpisodeWriter::create_with_options(path, &meta(seed), options).unwrap();
    for i in 0..n {
        w.write_step(&step(seed, i, n_points, i.is_multiple_of(10)))
            .unwrap();
        if i.is_multiple_of(50) {
            w.write_event(
                f64::from(i) * 0.1,
                EventLevel::Info,
                &format!("subgoal {}", i / 50),
            )
            .unwrap();
        }
    }
    w.finish(Some(true)).unwrap()
}

pub mod export_fixture;
