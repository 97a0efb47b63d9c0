//! `sadp-tui metrics`: continuation metrics (paper Table III), the tau sweep (Fig. 3) and score
//! timelines (Figs. 4–5) on held-out episodes with per-frame predictions.
//!
//! Episodes come from `--episodes DIR` (every `.mcap` in it) or from the store. Labels are the
//! store's latest revision when the episode is registered there, else the generator's labels
//! (runs of the recorded subgoal index). Scores are the recorded p_t, which must have been
//! produced with the labelled subgoal active on every frame (teacher forcing); `--predict BUNDLE`
//! re-scores each demonstration along its labels with the bundle's encoder instead.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};

use sadp_annotate::{
    Band, ContinuationMetrics, EpisodeScores, Provenance, SweepSeries, TimelinePlot,
    check_teacher_forced, evaluate, metrics_report, paper_taus, plot_score_timeline,
    plot_tau_sweep, table3, tau_sweep,
};
use sadp_sessions::{EpisodeReader, STORE_FILE, Store};

use crate::cmd::predict::{Loaded, Scored};
use crate::config::GlobalArgs;

/// Options of `sadp-tui metrics`.
#[derive(Debug, clap::Args)]
pub(crate) struct MetricsArgs {
    /// Folder of held-out episode files (.mcap); default: every episode in the store.
    #[arg(long, value_name = "DIR")]
    pub(crate) episodes: Option<PathBuf>,
    /// Only episodes of this task (snake_case name, e.g. put_rubbish_in_bin).
    #[arg(long)]
    pub(crate) task: Option<String>,
    /// Continuation threshold.
    #[arg(long, default_value_t = 0.2)]
    pub(crate) tau: f32,
    /// Folder for the report and the PNGs [default: <data folder>/reports/metrics].
    #[arg(long, value_name = "DIR")]
    pub(crate) out: Option<PathBuf>,
    /// Re-score every episode along its labels (teacher forcing) with this policy bundle;
    /// `--predict` alone: with each episode's task's bundle (the global --policy, else the
    /// bundle deployed for the task, else policies/<task>, else policies/default).
    #[arg(long, value_name = "BUNDLE", num_args = 0..=1, default_missing_value = "")]
    pub(crate) predict: Option<PathBuf>,
    /// Score timelines to draw (the first N episodes).
    #[arg(long, default_value_t = 4)]
    pub(crate) timelines: usize,
    /// Also write the results as JSON to this file: per task the Table III row at `--tau` and
    /// the tau sweep (for scripts such as sadp-experiments).
    #[arg(long, value_name = "FILE")]
    pub(crate) json: Option<PathBuf>,
}

pub(crate) fn run(global: &GlobalArgs, args: MetricsArgs) -> Result<()> {
    if !(args.tau > 0.0 && args.tau < 1.0) {
        bail!("--tau {} is not a threshold in (0, 1)", args.tau);
    }
    let data_dir = global.data_dir();
    let (episodes, dataset) = load(&data_dir, &args)?;
    if episodes.is_empty() {
        bail!("no episodes found in {dataset}");
    }
    let mut bundle_names: Vec<String> = Vec::new();
    let mut seen: Option<String> = None;
    let scored: Scored = match &args.predict {
        Some(dir) => {
            let explicit = (!dir.as_os_str().is_empty()).then(|| dir.clone());
            let (scored, names, note) =
                crate::cmd::predict::predict_all(global, explicit, episodes)?;
            bundle_names = names;
            seen = note;
            scored
        }
        None => episodes
            .into_iter()
            .map(|ep| {
                let active: Vec<u32> = ep.steps.iter().map(|s| s.frame.subgoal_index).collect();
                check_teacher_forced(&ep.name, &ep.labels, &active)?;
                let scores = ep.steps.iter().map(|s| s.frame.p_t).collect();
                if let Some(p) = &ep.meta.policy {
                    let n = format!("{} ({})", p.id, short(&p.hash));
                    if !bundle_names.contains(&n) {
                        bundle_names.push(n);
                    }
                }
                Ok((ep, scores))
            })
            .collect::<Result<_>>()?,
    };
    let mut by_task: BTreeMap<String, Vec<EpisodeScores>> = BTreeMap::new();
    for (ep, scores) in &scored {
        let e = EpisodeScores::new(&ep.name, &ep.meta.scene, ep.labels.clone(), scores)?;
        by_task.entry(ep.meta.scene.clone()).or_default().push(e);
    }
    let rows: Vec<(String, ContinuationMetrics)> = by_task
        .iter()
        .map(|(task, eps)| Ok((task.clone(), evaluate(eps, args.tau)?)))
        .collect::<Result<_>>()?;
    print!("{}", table3(&rows));
    for (task, m) in &rows {
        println!(
            "{task}: {} episodes, {} frames, {:.2} % of frames within ±0.05 of tau {:.2}",
            m.episodes,
            m.frames,
            100.0 * m.near_threshold,
            m.tau
        );
    }

    let out = super::report_dir(global, args.out.as_deref(), "metrics");
    std::fs::create_dir_all(&out)
        .with_context(|| format!("creating the report folder {}", out.display()))?;
    let mut seeds: Vec<u64> = scored.iter().map(|(e, _)| e.meta.seed).collect();
    seeds.sort_unstable();
    seeds.dedup();
    let mut sources: Vec<&str> = scored
        .iter()
        .map(|(e, _)| e.label_source.as_str())
        .collect();
    sources.sort_unstable();
    sources.dedup();
    let bundle = if bundle_names.is_empty() {
        "none recorded".to_owned()
    } else {
        bundle_names.join(", ")
    };
    let prov = Provenance {
        bundle: bundle.clone(),
        dataset: dataset.clone(),
        seeds,
        notes: vec![
            format!("labels: {}", sources.join(", ")),
            format!(
                "scores: {}",
                if args.predict.is_some() {
                    "re-predicted along the labels (teacher forcing)"
                } else {
                    "recorded p_t (checked: labelled subgoal active on every frame)"
                }
            ),
        ]
        .into_iter()
        .chain(seen)
        .collect(),
    };

    let taus = paper_taus();
    let series = by_task
        .iter()
        .map(|(task, eps)| {
            Ok(SweepSeries {
                label: task.clone(),
                points: tau_sweep(eps, &taus)?,
            })
        })
        .collect::<Result<Vec<_>>>()?;
    let mut figures = Vec::new();
    let sweep_png = out.join("tau_sweep.png");
    plot_tau_sweep(
        &sweep_png,
        &format!("Threshold sensitivity · bundle {bundle}"),
        &series,
        args.tau,
    )?;
    figures.push((
        "Tau sweep: F1 and missed transitions".to_owned(),
        "tau_sweep.png".to_owned(),
    ));
    for (ep, scores) in scored.iter().take(args.timelines) {
        let file = format!("timeline_{}.png", crate::headless::sanitize(&ep.name));
        let plot = TimelinePlot {
            title: format!("{} · {} · seed {}", ep.meta.scene, ep.name, ep.meta.seed),
            bands: ep
                .labels
                .segments()
                .iter()
                .map(|s| Band {
                    text: s.text.clone(),
                    first: s.first,
                    last: s.last,
                })
                .collect(),
            scores: scores.clone(),
            boundaries: ep.labels.segments().iter().map(|s| s.last).collect(),
            tau: args.tau,
        };
        plot_score_timeline(&out.join(&file), &plot)?;
        figures.push((format!("Scores of {}", ep.name), file));
    }
    let report = metrics_report(&prov, &rows, &figures);
    let report_path = out.join("metrics.md");
    std::fs::write(&report_path, report)
        .with_context(|| format!("writing {}", report_path.display()))?;
    println!("report: {}", report_path.display());
    for (_, f) in &figures {
        println!("figure: {}", out.join(f).display());
    }
    if let Some(path) = &args.json {
        let tasks: serde_json::Map<String, serde_json::Value> = rows
            .iter()
            .map(|(task, m)| {
                let sweep = series
                    .iter()
                    .find(|s| s.label == *task)
                    .map(|s| s.points.iter().map(metrics_json).collect::<Vec<_>>())
                    .unwrap_or_default();
                let mut row = metrics_json(m);
                row["sweep"] = serde_json::Value::from(sweep);
                (task.clone(), row)
            })
            .collect();
        let value = serde_json::json!({
            "tau": args.tau,
            "bundle": bundle,
            "predict": args.predict.as_ref().map(|p| p.display().to_string()),
            "dataset": dataset,
            "seeds": prov.seeds,
            "notes": prov.notes,
            "tasks": tasks,
        });
        crate::cmd::eval_json::write_json(path, &value)?;
        println!("json: {}", path.display());
    }
    Ok(())
}

/// One Table III row as JSON (rates in percent, as in the table).
fn metrics_json(m: &ContinuationMetrics) -> serde_json::Value {
    serde_json::json!({
        "tau": m.tau,
        "balanced_accuracy": 100.0 * m.balanced_accuracy,
        "precision": 100.0 * m.precision,
        "recall": 100.0 * m.recall,
        "f1": 100.0 * m.f1,
        "exact": 100.0 * m.exact,
        "early": 100.0 * m.early,
        "missed": 100.0 * m.missed,
        "near_threshold": 100.0 * m.near_threshold,
        "episodes": m.episodes,
        "frames": m.frames,
        "confusion": {"tp": m.confusion.tp, "fp": m.confusion.fp, "fn": m.confusion.fn_, "tn": m.confusion.tn},
        "segments": {"exact": m.timing.exact, "early": m.timing.early, "missed": m.timing.missed},
    })
}

fn short(hash: &str) -> &str {
    hash.get(..12).unwrap_or(hash)
}

/// Reads the episodes and their labels; returns them with a name for the dataset.
fn load(data_dir: &Path, args: &MetricsArgs) -> Result<(Vec<Loaded>, String)> {
    let store_file = data_dir.join(STORE_FILE);
    let store = if store_file.exists() {
        Some(
            Store::open(data_dir)
                .with_context(|| format!("opening the store in {}", data_dir.display()))?,
        )
    } else {
        None
    };
    let (paths, dataset) = match &args.episodes {
        Some(dir) => {
            let mut paths: Vec<PathBuf> = std::fs::read_dir(dir)
                .with_context(|| format!("reading the episode folder {}", dir.display()))?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.extension().is_some_and(|x| x == "mcap"))
                .collect();
            paths.sort();
            (paths, dir.display().to_string())
        }
        None => {
            let Some(store) = &store else {
                bail!(
                    "no store at {} and no --episodes DIR: nothing to evaluate",
                    store_file.display()
                );
            };
            let paths = store.episodes()?.into_iter().map(|r| r.path).collect();
            (paths, format!("store {}", store_file.display()))
        }
    };
    let mut out = Vec::new();
    for path in paths {
        let reader = EpisodeReader::open(&path)
            .with_context(|| format!("opening episode {}", path.display()))?;
        let meta = reader.meta().clone();
        if args.task.as_ref().is_some_and(|t| *t != meta.scene) {
            continue;
        }
        let steps = reader
            .read_steps()
            .with_context(|| format!("reading the frames of {}", path.display()))?;
        let stored = match &store {
            Some(s) => match s.episode_by_path(&path)? {
                Some(rec) => s.latest_labels(rec.id)?.map(|r| (r, rec.id)),
                None => None,
            },
            None => None,
        };
        let (labels, label_source) = match stored {
            Some((rev, id)) => (
                rev.labels,
                format!("store revision (episode {id}, rev {})", rev.revision),
            ),
            None => {
                let subgoals: Vec<u32> = steps.iter().map(|s| s.frame.subgoal_index).collect();
                let l = crate::labels::from_subgoals(&meta.plan, &subgoals)
                    .with_context(|| format!("generator labels of {}", path.display()))?;
                (l, "generator labels (recorded subgoal index)".to_owned())
            }
        };
        if labels.n_frames() as usize != steps.len() {
            bail!(
                "{}: labels cover {} frames, the file has {}",
                path.display(),
                labels.n_frames(),
                steps.len()
            );
        }
        let name = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| path.display().to_string());
        out.push(Loaded {
            name,
            meta,
            steps,
            labels,
            label_source,
        });
    }
    Ok((out, dataset))
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;
    use sadp_core::{
        EpisodeMeta, Frame, FrameSource, LabelSet, PolicyRef, Pose, RECORDER_VERSION, TaskId,
    };
    use sadp_sessions::{EpisodeWriter, StepRecord};

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        global: GlobalArgs,
    }

    /// Writes an episode of the rubbish task: 4 subgoals × `len` frames; p_t dips below tau on
    /// each boundary frame, except in segment 2 (missed); `active` shifts the recorded subgoal.
    fn write_episode(dir: &Path, name: &str, len: u32, shift: u32) {
        let task = TaskId::PutRubbishInBin;
        let plan = sadp_planner::plan_for_task(task, "").unwrap();
        let k = plan.subgoals.len() as u32;
        let meta = EpisodeMeta {
            instruction: plan.instruction.clone(),
            plan,
            robot_kind: "sim".into(),
            points_source: Some("truth".into()),
            scene: task.name().into(),
            seed: 7,
            policy: Some(PolicyRef {
                id: "bundle-x".into(),
                hash: "0123456789abcdef".into(),
            }),
            recorder_version: RECORDER_VERSION.into(),
            success: None,
            start_time: "2026-12-13T00:00:00Z".into(),
        };
        let mut w = EpisodeWriter::create(&dir.join(format!("{name}.mcap")), &meta).unwrap();
        let n = k * len;
        for f in 0..n {
            let seg = f / len;
            let active = ((f + shift) / len).min(k - 1);
            let boundary = f % len == len - 1;
            let p = if boundary && seg != 2 { 0.05 } else { 0.9 };
            let frame = Frame {
                step: f,
                t: f64::from(f) * 0.1,
                proprio: {
                    let mut v = vec![0.0f32; 20];
                    v[18] = 1.0; // qw
                    v
                },
                action: [0.0, 0.0, 0.3, 0.0, 0.0, 0.0, 1.0, 1.0],
                subgoal_index: active,
                p_t: Some(p),
                source: FrameSource::Policy,
            };
            w.write_step(&StepRecord {
                frame,
                target_points: vec![[0.1, 0.2, 0.3]],
                tcp: Pose::IDENTITY,
                rgb: None,
            })
            .unwrap();
        }
        w.finish(Some(true)).unwrap();
    }

    fn args(episodes: &Path, out: &Path) -> MetricsArgs {
        MetricsArgs {
            episodes: Some(episodes.to_path_buf()),
            task: None,
            tau: 0.2,
            out: Some(out.to_path_buf()),
            predict: None,
            timelines: 1,
            json: Some(out.join("metrics.json")),
        }
    }

    #[test]
    fn writes_table_iii_report_and_pngs() {
        let tmp = tempfile::tempdir().unwrap();
        let (eps, out, store) = (
            tmp.path().join("eps"),
            tmp.path().join("out"),
            tmp.path().join("data"),
        );
        std::fs::create_dir_all(&eps).unwrap();
        write_episode(&eps, "ep-a", 10, 0);
        write_episode(&eps, "ep-b", 12, 0);
        let cli = Cli::parse_from(["sadp-tui", "--store", store.to_str().unwrap()]);
        run(&cli.global, args(&eps, &out)).unwrap();
        let report = std::fs::read_to_string(out.join("metrics.md")).unwrap();
        // 4 segments per episode: 3 exact, 1 missed; P = 1, R = 0.75
        assert!(
            report.contains(
                "| put_rubbish_in_bin | 87.5 | 100.0 | 75.0 | 85.7 | 75.0 | 0.0 | 25.0 |"
            ),
            "{report}"
        );
        assert!(report.contains("bundle-x (0123456789ab)"), "{report}");
        assert!(report.contains("seeds: 7"), "{report}");
        assert!(report.contains("generator labels"), "{report}");
        for png in ["tau_sweep.png", "timeline_ep-a.png"] {
            let bytes = std::fs::read(out.join(png)).unwrap();
            assert!(bytes.starts_with(b"\x89PNG"), "{png}");
        }
        assert!(!out.join("timeline_ep-b.png").exists());
        let json: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap())
                .unwrap();
        let row = &json["tasks"]["put_rubbish_in_bin"];
        assert_eq!(row["episodes"], 2);
        assert!(
            (row["recall"].as_f64().unwrap() - 75.0).abs() < 1e-9,
            "{row}"
        );
        assert!(
            (row["missed"].as_f64().unwrap() - 25.0).abs() < 1e-9,
            "{row}"
        );
        let sweep = row["sweep"].as_array().unwrap();
        assert_eq!(sweep.len(), 99);
        assert!((sweep[19]["tau"].as_f64().unwrap() - 0.2).abs() < 1e-6);
        assert_eq!(sweep[19]["f1"], row["f1"], "the sweep at 0.2 is the row");
    }

    #[test]
    fn rollout_scores_off_the_labels_are_refused_with_a_hint() {
        let tmp = tempfile::tempdir().unwrap();
        let (eps, out) = (tmp.path().join("eps"), tmp.path().join("out"));
        std::fs::create_dir_all(&eps).unwrap();
        write_episode(&eps, "ep-a", 10, 0);
        // Labels come from the store: register the episode with boundaries moved by 2 frames.
        let data = tmp.path().join("data");
        let store = Store::open(&data).unwrap();
        let rec = store.register_episode(&eps.join("ep-a.mcap")).unwrap();
        let labels = store.latest_labels(rec.id).unwrap().map(|r| r.labels);
        let labels = match labels {
            Some(l) => l,
            None => LabelSet::from_continuation(
                &(0..rec.n_frames)
                    .map(|f| u8::from(f % 10 != 9))
                    .collect::<Vec<_>>(),
                &rec.meta.plan.texts(),
            )
            .unwrap(),
        };
        let mut segs = labels.into_segments();
        segs[0].last -= 2;
        segs[1].first -= 2;
        let moved = LabelSet::new(rec.n_frames, segs).unwrap();
        store
            .add_label_revision(rec.id, &moved, "test", "move boundary 0")
            .unwrap();
        drop(store);
        let cli = Cli::parse_from(["sadp-tui", "--store", data.to_str().unwrap()]);
        let err = run(&cli.global, args(&eps, &out)).unwrap_err();
        let msg = format!("{err:#}");
        assert!(
            msg.contains("frame 8: recorded p_t is for subgoal 0"),
            "{msg}"
        );
        assert!(msg.contains("--predict"), "{msg}");
    }
}
