//! Continuation metrics and the tau sweep over 30 held-out episodes × 150 frames (paper: 30
//! held-out demonstrations per task).
#![allow(clippy::unwrap_used)] // bench setup

use criterion::{Criterion, criterion_group, criterion_main};
use sadp_annotate::{EpisodeScores, evaluate, paper_taus, tau_sweep};
use sadp_core::{LabelSet, Segment};

fn episodes() -> Vec<EpisodeScores> {
    (0..30u32)
        .map(|e| {
            // 4 or 5 segments of uneven length over 150 frames
            let k = 4 + e % 2;
            let ends: Vec<u32> = (1..=k)
                .map(|i| i * 150 / k - 1 - (e % 3) * (i < k) as u32)
                .collect();
            let mut first = 0;
            let segs = ends
                .iter()
                .enumerate()
                .map(|(i, &last)| {
                    let s = Segment::new(format!("subgoal {i}"), first, last);
                    first = last + 1;
                    s
                })
                .collect();
            let labels = LabelSet::new(150, segs).unwrap();
            let scores: Vec<Option<f32>> = (0..150u32)
                .map(|f| {
                    let d = ends.iter().map(|&b| b.abs_diff(f + e % 2)).min().unwrap();
                    let wobble = ((f * 7 + e * 13) % 17) as f32 / 170.0;
                    Some((1.0 - (-(d as f32) * 0.8).exp() + wobble).clamp(0.0, 1.0))
                })
                .collect();
            EpisodeScores::new(format!("ep{e}"), "bench", labels, &scores).unwrap()
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let eps = episodes();
    let taus = paper_taus();
    c.bench_function("metrics_30x150_tau0.2", |b| {
        b.iter(|| evaluate(&eps, 0.2).unwrap())
    });
    c.bench_function("tau_sweep_30x150_99taus", |b| {
        b.iter(|| tau_sweep(&eps, &taus).unwrap())
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
