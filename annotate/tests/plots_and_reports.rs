//! Figures and reports: PNGs are written and decodable; tables have the paper's shape.
#![allow(clippy::unwrap_used)] // test helpers outside #[test] fns

use sadp_annotate::{
    Band, EpisodeScores, Provenance, SeedSuccess, SweepSeries, TaskSuccess, TimelinePlot, evaluate,
    mean_std, metrics_report, paper_taus, plot_score_timeline, plot_tau_sweep, table1, table3,
    table3_row, tau_sweep,
};
use sadp_core::{LabelSet, Segment};

fn episode(ends: &[u32], scores: &[f32]) -> EpisodeScores {
    let mut first = 0;
    let segs = ends
        .iter()
        .enumerate()
        .map(|(i, &last)| {
            let s = Segment::new(format!("subgoal number {i}"), first, last);
            first = last + 1;
            s
        })
        .collect();
    let l = LabelSet::new(first, segs).unwrap();
    let s: Vec<Option<f32>> = scores.iter().copied().map(Some).collect();
    EpisodeScores::new("ep", "task", l, &s).unwrap()
}

/// A smooth synthetic score: high inside segments, dipping at each boundary.
fn synthetic(ends: &[u32], lag: i64) -> Vec<f32> {
    let n = ends.last().unwrap() + 1;
    (0..n)
        .map(|f| {
            let d = ends
                .iter()
                .map(|&e| (i64::from(f) - i64::from(e) - lag).abs())
                .min()
                .unwrap();
            (1.0 - (-(d as f32) * 0.9).exp() * 0.97).clamp(0.0, 1.0)
        })
        .collect()
}

fn is_png(path: &std::path::Path) -> bool {
    let bytes = std::fs::read(path).unwrap();
    bytes.len() > 2000 && bytes.starts_with(b"\x89PNG\r\n\x1a\n")
}

fn out_dir() -> std::path::PathBuf {
    let d = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("annotate-plots");
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn tau_sweep_png_is_written() {
    let ends = [29, 59, 99, 149];
    let a = episode(&ends, &synthetic(&ends, 0));
    let b = episode(&ends, &synthetic(&ends, 2));
    let taus = paper_taus();
    let series = vec![
        SweepSeries {
            label: "put_rubbish_in_bin".into(),
            points: tau_sweep(&[a], &taus).unwrap(),
        },
        SweepSeries {
            label: "open_drawer".into(),
            points: tau_sweep(&[b], &taus).unwrap(),
        },
    ];
    let path = out_dir().join("tau_sweep.png");
    plot_tau_sweep(
        &path,
        "Threshold sensitivity (bundle test, 2 episodes)",
        &series,
        0.2,
    )
    .unwrap();
    assert!(is_png(&path));
}

#[test]
fn timeline_png_is_written_with_gaps_in_scores() {
    let ends = [29, 59, 99, 149];
    let mut scores: Vec<Option<f32>> = synthetic(&ends, 1).into_iter().map(Some).collect();
    scores[10] = None;
    let texts = [
        "grasp the rubbish",
        "lift the rubbish to a safe height",
        "move the rubbish above the bin",
        "release the rubbish into the bin",
    ];
    let mut first = 0;
    let bands = ends
        .iter()
        .zip(texts)
        .map(|(&last, t)| {
            let b = Band {
                text: t.into(),
                first,
                last,
            };
            first = last + 1;
            b
        })
        .collect();
    let plot = TimelinePlot {
        title: "put_rubbish_in_bin · episode 3".into(),
        bands,
        scores,
        boundaries: ends[..3].to_vec(),
        tau: 0.2,
    };
    let path = out_dir().join("timeline.png");
    plot_score_timeline(&path, &plot).unwrap();
    assert!(is_png(&path));
    let empty = TimelinePlot {
        title: "x".into(),
        bands: vec![],
        scores: vec![],
        boundaries: vec![],
        tau: 0.2,
    };
    assert!(plot_score_timeline(&out_dir().join("empty.png"), &empty).is_err());
}

#[test]
fn table3_row_matches_the_paper_format() {
    // 1 early, 1 missed, 1 exact; P = R = 2/3 (see metrics_cases.rs)
    let scores = [0.9, 0.8, 0.1, 0.05, 0.9, 0.7, 0.3, 0.9, 0.6, 0.15];
    let m = evaluate(&[episode(&[3, 6, 9], &scores)], 0.2).unwrap();
    assert_eq!(
        table3_row("T", &m),
        "| T | 76.2 | 66.7 | 66.7 | 66.7 | 33.3 | 33.3 | 33.3 |"
    );
    let perfect = evaluate(&[episode(&[1], &[0.9, 0.1])], 0.2).unwrap();
    let t = table3(&[("A".into(), m), ("B".into(), perfect)]);
    assert!(
        t.contains("| Average | 88.1 | 83.3 | 83.3 | 83.3 | 66.7 | 16.7 | 16.7 |"),
        "{t}"
    );
}

#[test]
fn table1_uses_the_sample_std_over_seeds() {
    // The paper's 93.3 ± 7.6 is seeds at 85, 95, 100 % (17, 19, 20 of 20).
    let seeds = [(0, 17), (1, 19), (2, 20)]
        .map(|(seed, successes)| SeedSuccess {
            seed,
            successes,
            episodes: 20,
        })
        .to_vec();
    let t = TaskSuccess {
        task: "put_rubbish_in_bin".into(),
        seeds,
    };
    let (m, sd) = t.mean_std();
    assert!(
        (m - 93.333).abs() < 1e-3 && (sd - 7.638).abs() < 1e-3,
        "{m} {sd}"
    );
    let table = table1("SADP", &[t]);
    assert!(table.contains("| SADP | 93.3 ± 7.6 | 93.3 |"), "{table}");
    assert_eq!(mean_std(&[50.0]), (50.0, 0.0));
    assert_eq!(mean_std(&[]), (0.0, 0.0));
}

#[test]
fn reports_name_bundle_dataset_and_seeds() {
    let m = evaluate(&[episode(&[1], &[0.9, 0.1])], 0.2).unwrap();
    let prov = Provenance {
        bundle: "models/sadp-rubbish".into(),
        dataset: "data/heldout".into(),
        seeds: vec![0, 1, 2],
        notes: vec!["labels: store latest revision".into()],
    };
    let r = metrics_report(
        &prov,
        &[("put_rubbish_in_bin".into(), m)],
        &[("tau sweep".into(), "tau_sweep.png".into())],
    );
    for needle in [
        "bundle: `models/sadp-rubbish`",
        "dataset: `data/heldout`",
        "seeds: 0, 1, 2",
        "| put_rubbish_in_bin | 100.0 |",
        "![tau sweep](tau_sweep.png)",
        "tau: 0.20",
    ] {
        assert!(r.contains(needle), "missing {needle:?} in\n{r}");
    }
}

#[test]
fn subgoal_progress_counts_episodes_in_order_and_names_the_bottleneck() {
    use sadp_annotate::{SubgoalProgress, progress_table};
    let mut p = SubgoalProgress::new(
        "put_item_in_drawer",
        vec!["open | pull".into(), "grasp".into(), "place".into()],
    );
    // 4 episodes: stuck before subgoal 1, two stuck before subgoal 2, one finished.
    p.add(0, 0);
    p.add(1, 1);
    p.add(1, 2);
    p.add(3, 9);
    assert_eq!(p.reached, vec![3, 1, 1]);
    assert_eq!(p.active_at_end, vec![1, 1, 1, 1]);
    assert_eq!(p.episodes, 4);
    // Subgoal 2 lost 2 episodes, subgoal 1 lost 1: the bottleneck is subgoal 2 (index 1).
    assert_eq!(p.bottleneck(), Some((1, 2)));
    let table = progress_table(std::slice::from_ref(&p));
    assert!(
        table.contains("| put_item_in_drawer | 1 | open \\| pull | 3/4 | 1 |"),
        "{table}"
    );
    assert!(
        table.contains("| put_item_in_drawer | end | (plan finished) | | 1 |"),
        "{table}"
    );
    let mut all = SubgoalProgress::new("t", vec!["a".into()]);
    all.add(1, 1);
    assert_eq!(all.bottleneck(), None);
}
