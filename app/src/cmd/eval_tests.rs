//! Tests of `sadp-tui eval`: its command line, `--tau`, `--json` and its refusals.

use super::*;
use clap::Parser;

#[derive(Parser)]
struct Cli {
    #[command(flatten)]
    global: GlobalArgs,
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(clap::Subcommand)]
enum Cmd {
    Eval(EvalArgs),
}

fn parse(args: &[&str]) -> (GlobalArgs, EvalArgs) {
    let cli = Cli::parse_from(["sadp-tui", "eval"].iter().chain(args));
    let Cmd::Eval(e) = cli.cmd;
    (cli.global, e)
}

#[test]
fn the_default_seeds_are_unseen_scenes() {
    let (_, e) = parse(&["--task", "open_drawer"]);
    assert_eq!(e.seeds, vec![1, 2, 3]);
    // The rule for bundles that do not record their scenes (eval_scenes.rs tests the rest).
    assert_eq!(
        seen_scenes_note(TaskId::OpenDrawer, None, &e.seeds, 20),
        None
    );
}

#[test]
fn parses_the_paper_protocol() {
    let (_, e) = parse(&[
        "--task",
        "put_rubbish_in_bin",
        "--episodes",
        "20",
        "--seeds",
        "0,1,2",
        "--switch",
        "oracle",
    ]);
    assert_eq!(e.task, vec!["put_rubbish_in_bin"]);
    assert_eq!((e.episodes, e.seeds.clone()), (20, vec![0, 1, 2]));
    assert_eq!(e.switch, SwitchArg::Oracle);
    assert_eq!(e.max_steps, 150);
}

#[test]
fn json_results_hold_every_seed_and_the_bundle() {
    let (_, e) = parse(&["--task", "open_drawer", "--seeds", "0,1", "--episodes", "4"]);
    let results = vec![TaskSuccess {
        task: "open_drawer".into(),
        seeds: vec![
            SeedSuccess {
                seed: 0,
                successes: 3,
                episodes: 4,
            },
            SeedSuccess {
                seed: 1,
                successes: 1,
                episodes: 4,
            },
        ],
    }];
    let bundle = TaskBundle {
        dir: "policies/open_drawer".into(),
        label: "policies/open_drawer".into(),
        describe: "b (sadp, relative actions, tau 0.20)".into(),
        policy: sadp_core::PolicyRef {
            id: "b".into(),
            hash: "abc".into(),
        },
        tau: Some(0.3),
    };
    let mut reach = SubgoalProgress::new("open_drawer", vec!["grasp".into(), "pull".into()]);
    reach.add(2, 2);
    reach.add(1, 2);
    let v = results_json(
        &run_info(&e),
        "sim",
        std::slice::from_ref(&bundle),
        2,
        &results,
        std::slice::from_ref(&reach),
        &[vec![EpisodeOutcome {
            seed: 1,
            scene: 100_003,
            success: false,
            steps: 150,
            reached: Some(1),
            active_at_end: 1,
            clamps: Clamps::default(),
            file: Some("episodes/x.mcap".into()),
            takeover: None,
        }]],
    );
    assert_eq!(v["tasks"][0]["episodes"][0]["scene"], 100_003);
    assert_eq!(v["tasks"][0]["episodes"][0]["success"], false);
    assert_eq!(v["tasks"][0]["episodes"][0]["file"], "episodes/x.mcap");
    assert_eq!(v["tasks"][0]["subgoals"][0]["reached"], 2);
    assert_eq!(v["tasks"][0]["subgoals"][1]["reached"], 1);
    assert_eq!(v["tasks"][0]["plan_finished"], 2);
    assert_eq!(v["bundle_hash"], "abc");
    assert_eq!(v["tasks"][0]["policy"], "policies/open_drawer");
    assert_eq!(v["tasks"][0]["bundle_hash"], "abc");
    assert_eq!(v["tasks"][0]["tau"].as_f64(), Some(0.3));
    let mut other = bundle.clone();
    other.dir = "policies/default".into();
    other.label = "policies/default (multi-task fallback)".into();
    let text = bundles_text(
        &[TaskId::OpenDrawer, TaskId::CloseDrawer],
        &[bundle.clone(), other],
    );
    assert!(
        text.starts_with("open_drawer: policies/open_drawer (b (sadp")
            && text.contains("; close_drawer: policies/default (multi-task fallback)"),
        "{text}"
    );
    assert_eq!(
        bundles_text(&[TaskId::OpenDrawer], std::slice::from_ref(&bundle)),
        "policies/open_drawer (b (sadp, relative actions, tau 0.20))"
    );
    assert_eq!(v["switch"], "predicted");
    assert_eq!(v["refused"], 2);
    let t = &v["tasks"][0];
    assert_eq!(t["seeds"][0]["rate"], 75.0);
    assert_eq!(t["seeds"][1]["successes"], 1);
    assert_eq!(t["mean"], 50.0);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("sub/eval.json");
    write_json(&path, &v).unwrap();
    let back: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    assert_eq!(back, v);
}

#[test]
fn tau_overrides_predicted_switching_only_and_must_be_a_threshold() {
    let (_, e) = parse(&["--task", "open_drawer", "--tau", "0.4"]);
    assert_eq!(e.tau, Some(0.4));
    assert!(check_tau(e.tau, e.switch).is_ok());
    assert!(check_tau(None, SwitchArg::Oracle).is_ok());
    for (tau, switch, says) in [
        (
            1.5,
            SwitchArg::Predicted,
            "--tau 1.5: the threshold must be in [0, 1]",
        ),
        (-0.1, SwitchArg::Predicted, "must be in [0, 1]"),
        (f32::NAN, SwitchArg::Predicted, "must be in [0, 1]"),
        (0.3, SwitchArg::Oracle, "--switch oracle uses none"),
    ] {
        let err = check_tau(Some(tau), switch).unwrap_err().to_string();
        assert!(err.contains(says) && !err.contains('\n'), "{err}");
    }
    // Refused before any bundle loads or robot opens.
    let (g, e) = parse(&[
        "--task",
        "open_drawer",
        "--switch",
        "oracle",
        "--tau",
        "0.3",
    ]);
    let err = format!("{:#}", run(&g, e).unwrap_err());
    assert!(err.contains("--switch oracle uses none"), "{err}");
}

#[test]
fn refuses_unknown_tasks_and_robots_without_a_success_predicate() {
    let (g, e) = parse(&["--task", "fold_laundry"]);
    let err = format!("{:#}", run(&g, e).unwrap_err());
    assert!(err.contains("--task fold_laundry"), "{err}");
    let (g, e) = parse(&["--task", "open_drawer", "--robot", "kinematic"]);
    let err = format!("{:#}", run(&g, e).unwrap_err());
    assert!(err.contains("no success predicate"), "{err}");
}

#[test]
fn only_a_perception_failure_at_an_episodes_start_fails_just_that_episode() {
    let lost = anyhow::Error::from(sadp_robot::RobotError::Perception(
        "target selection: pick the cluster showing \"drawer\"".into(),
    ))
    .context("first observation");
    assert!(perception_failed(&lost));
    let dropped = anyhow::Error::from(sadp_robot::RobotError::Connection {
        endpoint: "127.0.0.1:30004".into(),
        reason: "reset by peer".into(),
    })
    .context("first observation");
    assert!(
        !perception_failed(&dropped),
        "a dropped robot aborts the run"
    );
    assert!(!perception_failed(&anyhow::anyhow!(
        "a bundle that refuses the plan"
    )));
    let o = EpisodeOutcome::not_started(7, 700_003);
    assert_eq!(
        (o.success, o.steps, o.reached, o.file),
        (false, 0, Some(0), None)
    );
}
