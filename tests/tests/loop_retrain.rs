//! The whole retraining loop (issue 10), headless, through the real binaries: scripted demos →
//! review / queue → export (MiniLM) → train (sadp-train, tiny network) → deploy → record
//! rollouts with the deployed bundle → fix a boundary → accept / queue → export → train →
//! deploy the new bundle → run it. Every state is asserted in the store: review states, label
//! revisions, the queue (queued → exported → training → trained → deployed), the bundles'
//! deployed flag, which bundle each rollout ran, and that the deployed bundle's provenance
//! names the exported training set (its folder and the SHA-256 of its manifest).
//!
//! Needs the workspace `.venv` (sadp-train) and `models/text-encoder` (`make setup`); without
//! them it prints why and skips. The rollouts run on the kinematic stand-in robot: a policy
//! trained for two epochs commands poses the simulator rightly refuses, and this test checks the
//! workstation's loop, not manipulation.

use std::ffi::OsStr;
use std::path::{Path, PathBuf};
use std::process::Output;

use sadp_core::FrameSource;
use sadp_e2e::{Workspace, assert_ok, workspace_root};
use sadp_sessions::{EpisodeId, EpisodeReader, QueueState, ReviewState, Store};

const TASK: &str = "open_drawer";

/// Deploys the bundle at `index` in the queue screen's bundle list (registration order).
fn deploy_script(index: usize) -> String {
    let mut s = String::from("screen queue\n");
    for _ in 0..index {
        s.push_str("bundle_down\n");
    }
    s.push_str("deploy_selected\nsnapshot deployed\nquit\n");
    s
}

/// Two rollouts with the policy sadp-tui loads by itself (no --policy): the first holds the
/// subgoal for 10 frames, then the operator switches (a known boundary to fix later).
const ROLLOUTS: &str = r#"
set_task "open the drawer"
plan
plan_accept
toggle_hold
step 10
force_switch
step 12
snapshot first
save_episode
reset
step 15
save_episode
quit
"#;

const RUN_NEW: &str = r#"
set_task "open the drawer"
plan
plan_accept
step 15
snapshot run
save_episode
quit
"#;

struct Loop {
    ws: Workspace,
    venv: PathBuf,
}

impl Loop {
    /// `sadp-tui --store DATA ARGS…` from the workspace root, with no policy or store taken
    /// from the environment.
    fn tui<S: AsRef<OsStr>>(&self, args: &[S]) -> Output {
        self.ws
            .tui()
            .args(args)
            .current_dir(workspace_root())
            .output()
            .expect("run sadp-tui")
    }

    /// A headless script on the kinematic robot; `policy` is passed only when given, so
    /// without it sadp-tui picks the bundle deployed in the store.
    fn script(&self, name: &str, text: &str, policy: Option<&Path>) -> Output {
        let path = self.ws.dir.path().join(format!("{name}.script"));
        std::fs::write(&path, text).expect("write script");
        let mut args: Vec<&OsStr> = vec![
            "--headless".as_ref(),
            "--script".as_ref(),
            path.as_os_str(),
            "--robot".as_ref(),
            "kinematic".as_ref(),
        ];
        let snaps = self.ws.snapshots();
        args.extend(["--snapshots".as_ref(), snaps.as_os_str()]);
        if let Some(p) = policy {
            args.extend(["--policy".as_ref(), p.as_os_str()]);
        }
        self.tui(&args)
    }

    /// `sadp-tui train SET` for two epochs of the tiny network through a wrapper that records
    /// the queue states the store holds while sadp-train runs.
    fn train(&self, set: &Path) -> (Output, Vec<String>) {
        let seen = self.ws.dir.path().join("states-during-training.txt");
        let wrapper = self.ws.dir.path().join("sadp-train-wrapper.sh");
        let store = self.ws.data().join(sadp_sessions::STORE_FILE);
        std::fs::write(
            &wrapper,
            format!(
                "#!/bin/sh\n\"{py}\" -c 'import sqlite3, sys\nc = sqlite3.connect(sys.argv[1])\n\
                 print(\"\\n\".join(s for (s,) in c.execute(\"SELECT state FROM queue ORDER BY id\")))' \
                 \"{store}\" > \"{seen}\" || exit 3\nexec \"{real}\" \"$@\"\n",
                py = self.venv.join("bin/python").display(),
                store = store.display(),
                seen = seen.display(),
                real = self.venv.join("bin/sadp-train").display(),
            ),
        )
        .expect("write wrapper");
        make_executable(&wrapper);
        let out = self.tui(&[
            "train".as_ref(),
            set.as_os_str(),
            "--epochs".as_ref(),
            "2".as_ref(),
            "--sadp-train".as_ref(),
            wrapper.as_os_str(),
            "--".as_ref(),
            "--tiny".as_ref(),
            "--threads".as_ref(),
            "1".as_ref(),
        ] as &[&OsStr]);
        let states = std::fs::read_to_string(&seen)
            .unwrap_or_default()
            .lines()
            .map(str::to_owned)
            .collect();
        (out, states)
    }

    /// `sadp-tui ARGS… --out DIR` (DIR under the workspace, named `out`), which must succeed:
    /// its stderr and the report `file` it wrote there.
    fn report(&self, args: &[&OsStr], out: &str, file: &str) -> (String, String) {
        let dir = self.ws.dir.path().join(out);
        let mut argv = args.to_vec();
        argv.extend(["--out".as_ref(), dir.as_os_str()]);
        let output = self.tui(&argv);
        assert_ok(&output);
        let report = std::fs::read_to_string(dir.join(file))
            .unwrap_or_else(|e| panic!("{}: {e}", dir.join(file).display()));
        (String::from_utf8_lossy(&output.stderr).into_owned(), report)
    }

    fn store(&self) -> Store {
        Store::open(&self.ws.data()).expect("store")
    }
}

#[cfg(unix)]
fn make_executable(path: &Path) {
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o755)).expect("chmod");
}

/// Why the loop cannot run here, if it cannot.
fn missing_prerequisite(root: &Path) -> Option<String> {
    let venv = root.join(".venv");
    if !venv.join("bin/sadp-train").is_file() {
        return Some(format!(
            "{} not found (make setup installs the trainer)",
            venv.join("bin/sadp-train").display()
        ));
    }
    let enc = root.join("models/text-encoder/encoder.json");
    if !enc.is_file() {
        return Some(format!(
            "{} not found (make setup exports the text encoder)",
            enc.display()
        ));
    }
    None
}

fn states(store: &Store, ids: &[sadp_sessions::QueueEntryId]) -> Vec<QueueState> {
    ids.iter()
        .map(|&id| store.queue_entry(id).expect("entry").state)
        .collect()
}

/// The policy a recorded episode ran, as (bundle hash, every frame driven by it with a p_t).
fn episode_policy(store: &Store, id: EpisodeId) -> (String, bool) {
    let rec = store.episode(id).expect("episode");
    let reader = EpisodeReader::open(&rec.path).expect("episode file");
    let hash = reader
        .meta()
        .policy
        .as_ref()
        .map(|p| p.hash.clone())
        .unwrap_or_default();
    let steps = reader.read_steps().expect("steps");
    let driven = !steps.is_empty()
        && steps
            .iter()
            .all(|s| s.frame.source == FrameSource::Policy && s.frame.p_t.is_some());
    (hash, driven)
}

#[test]
fn record_fix_queue_export_train_deploy_run() {
    let root = workspace_root();
    if let Some(why) = missing_prerequisite(&root) {
        eprintln!("loop_retrain skipped: {why}");
        return;
    }
    let lp = Loop {
        ws: Workspace::new(),
        venv: root.join(".venv"),
    };

    // ── scripted demonstrations, bulk review, queue ──
    assert_ok(&lp.tui(&[
        "generate",
        "--task",
        TASK,
        "--episodes",
        "2",
        "--seed",
        "0",
        "--quiet",
    ]));
    let store = lp.store();
    let demos = store.episodes().expect("episodes");
    assert_eq!(demos.len(), 2);
    for d in &demos {
        assert_eq!(d.review, ReviewState::Unreviewed);
        let revs = store.label_revisions(d.id).expect("revisions");
        assert_eq!(revs.len(), 1, "the generator's labels are revision 1");
    }
    assert_ok(&lp.tui(&["review", "--accept-unreviewed", "--queue"]));
    let first: Vec<_> = store
        .queue_entries(None)
        .expect("queue")
        .iter()
        .map(|q| q.id)
        .collect();
    assert_eq!(first.len(), 2);
    assert_eq!(states(&store, &first), [QueueState::Queued; 2]);
    for d in &demos {
        assert_eq!(
            store.episode(d.id).expect("episode").review,
            ReviewState::Accepted
        );
    }

    // ── export with the real text encoder ──
    let set1 = lp.ws.dir.path().join("set1");
    assert_ok(&lp.tui(&[
        "export".as_ref(),
        "--out".as_ref(),
        set1.as_os_str(),
        "--encoder".as_ref(),
        root.join("models/text-encoder").as_os_str(),
    ] as &[&OsStr]));
    assert_eq!(states(&store, &first), [QueueState::Exported; 2]);
    let exports = store.exports().expect("exports");
    assert_eq!(exports.len(), 1);
    assert_eq!(exports[0].n_episodes, 2);

    // ── train: exported → training (while sadp-train runs) → trained ──
    let (out, during) = lp.train(&set1);
    assert_ok(&out);
    assert_eq!(during, ["training", "training"], "states while training");
    assert_eq!(states(&store, &first), [QueueState::Trained; 2]);
    let b1 = store
        .bundle("set1-sadp-s0")
        .expect("first bundle registered");
    assert!(!b1.deployed);
    for &id in &first {
        assert_eq!(
            store.queue_entry(id).expect("entry").bundle.as_deref(),
            Some("set1-sadp-s0")
        );
    }

    // ── deploy it in the workstation's queue screen: trained → deployed ──
    assert_ok(&lp.script("deploy1", &deploy_script(0), None));
    assert!(store.bundle("set1-sadp-s0").expect("bundle").deployed);
    assert_eq!(states(&store, &first), [QueueState::Deployed; 2]);
    let snap = lp.ws.snapshot("deployed");
    assert!(snap.contains("set1-sadp-s0"), "{snap}");

    // ── record rollouts: sadp-tui without --policy runs the deployed bundle ──
    assert_ok(&lp.script("rollouts", ROLLOUTS, None));
    let hash1 = sadp_policy::bundle_hash(&b1.path).expect("bundle hash");
    let eps = store.episodes().expect("episodes");
    assert_eq!(eps.len(), 4, "two demonstrations and two rollouts");
    let (rollout, second_rollout) = (eps[2].id, eps[3].id);
    for &id in &[rollout, second_rollout] {
        let (hash, driven) = episode_policy(&store, id);
        assert_eq!(hash, hash1, "episode {id} ran the deployed bundle");
        assert!(
            driven,
            "episode {id}: every frame from the policy, with p_t"
        );
        assert_eq!(
            store.episode(id).expect("episode").review,
            ReviewState::Unreviewed
        );
    }

    // ── fix a boundary of the first rollout, accept it, queue it ──
    let fix = format!(
        "open_episode {}\nboundary_move 1 -3\nlabels_save\nepisode_accept\nqueue_episode\nquit\n",
        rollout.0
    );
    assert_ok(&lp.script("fix", &fix, None));
    let revs = store.label_revisions(rollout).expect("revisions");
    assert_eq!(
        revs.len(),
        2,
        "the recorded labels are kept, the fix is new"
    );
    assert_eq!(revs[0].labels.segments()[0].last, 10, "held 10 frames");
    assert_eq!(revs[1].labels.segments()[0].last, 7);
    assert_eq!(revs[1].labels.segments()[1].first, 8);
    assert!(!revs[1].reason.is_empty());
    assert_eq!(
        store.latest_labels(rollout).expect("labels").map(|r| r.id),
        Some(revs[1].id)
    );
    assert_eq!(
        store.episode(rollout).expect("episode").review,
        ReviewState::Accepted
    );
    let queued: Vec<_> = store
        .queue_entries(Some(QueueState::Queued))
        .expect("queue");
    assert_eq!(queued.len(), 1);
    assert_eq!(queued[0].episode, rollout);
    let second = [queued[0].id];

    // ── export again: only the new entry; its fixed labels go into the set ──
    let set2 = lp.ws.dir.path().join("set2");
    assert_ok(&lp.tui(&[
        "export".as_ref(),
        "--out".as_ref(),
        set2.as_os_str(),
        "--encoder".as_ref(),
        root.join("models/text-encoder").as_os_str(),
    ] as &[&OsStr]));
    assert_eq!(states(&store, &second), [QueueState::Exported]);
    assert_eq!(states(&store, &first), [QueueState::Deployed; 2]);
    let manifest: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(set2.join("manifest.json")).expect("manifest"),
    )
    .expect("manifest JSON");
    let episodes = manifest["episodes"].as_array().expect("episodes");
    assert_eq!(episodes.len(), 1);
    assert_eq!(episodes[0]["store_id"], rollout.0);
    assert_eq!(episodes[0]["label_revision"], revs[1].id.0);
    assert_eq!(episodes[0]["segments"][0]["last"], 7);

    // ── train again, deploy the new bundle (the second in the list) ──
    let (out, during) = lp.train(&set2);
    assert_ok(&out);
    assert_eq!(during, ["deployed", "deployed", "training"]);
    assert_eq!(states(&store, &second), [QueueState::Trained]);
    assert_ok(&lp.script("deploy2", &deploy_script(1), None));
    let b2 = store.bundle("set2-sadp-s0").expect("second bundle");
    assert!(b2.deployed);
    assert!(!store.bundle("set1-sadp-s0").expect("first").deployed);
    assert_eq!(
        store.deployed_bundle().expect("deployed").map(|b| b.id),
        Some(b2.id.clone())
    );
    assert_eq!(states(&store, &second), [QueueState::Deployed]);
    assert_eq!(states(&store, &first), [QueueState::Deployed; 2]);

    // ── the deployed bundle's provenance names the exported training set ──
    let prov = &b2.provenance;
    let set2_abs = set2.canonicalize().expect("set2");
    assert_eq!(
        prov["dataset"].as_str().map(PathBuf::from),
        Some(set2_abs.clone()),
        "{prov}"
    );
    let manifest_hash =
        sadp_sessions::sha256_file(&set2.join("manifest.json")).expect("manifest hash");
    assert_eq!(
        prov["dataset_manifest_sha256"],
        manifest_hash.as_str(),
        "{prov}"
    );
    assert_eq!(prov["epochs"], 2);
    let exports = store.exports().expect("exports");
    assert_eq!(exports.len(), 2);
    assert_eq!(
        PathBuf::from(&exports[1].dir).canonicalize().ok(),
        Some(set2_abs),
        "the store's export record is the same folder"
    );
    assert_eq!(
        manifest["dataset_sha256"],
        exports[1].dataset_sha256.as_str(),
        "the manifest names the export's dataset file"
    );

    // ── eval warns of the evaluation scenes a bundle was trained on ──
    // The first bundle's training set is the two generated demonstrations, one of them held out
    // for the gate: its provenance names the scene seed of the other, and eval seed 0's scenes 0
    // and 1 are warned where they are that one.
    let b1 = store.bundle("set1-sadp-s0").expect("first bundle");
    let held_out: Vec<&str> = b1.provenance["data_report"]["holdout_episodes"]
        .as_array()
        .map(|a| a.iter().filter_map(|f| f.as_str()).collect())
        .unwrap_or_default();
    let ranges: Vec<(u64, u64)> = b1.provenance["data_report"]["scenes"][TASK]
        .as_array()
        .map(|r| {
            r.iter()
                .filter_map(|r| Some((r[0].as_u64()?, r[1].as_u64()?)))
                .collect()
        })
        .unwrap_or_default();
    let seen = |s: u64| ranges.iter().any(|&(a, b)| (a..=b).contains(&s));
    let is_held_out =
        |d: &sadp_sessions::EpisodeRecord| held_out.contains(&d.path.to_string_lossy().as_ref());
    assert!(
        held_out.len() == 1 && demos.iter().all(|d| seen(d.meta.seed) != is_held_out(d)),
        "{:?} vs {}",
        demos.iter().map(|d| d.meta.seed).collect::<Vec<_>>(),
        b1.provenance
    );
    let n = (0..2).filter(|&s| seen(s)).count();
    let (stderr, eval_md) = lp.report(
        &[
            "eval".as_ref(),
            "--task".as_ref(),
            TASK.as_ref(),
            "--episodes".as_ref(),
            "2".as_ref(),
            "--seeds".as_ref(),
            "0".as_ref(),
            "--max-steps".as_ref(),
            "3".as_ref(),
            "--policy".as_ref(),
            b1.path.as_os_str(),
        ],
        "eval-seen",
        "eval.md",
    );
    let want =
        format!("{TASK}: {n} of 2 evaluation scenes are scenes of the bundle's training set");
    for text in [stderr.as_str(), eval_md.as_str()] {
        assert_eq!(text.contains(&want), n > 0, "{want:?} in\n{text}");
        assert!(!text.contains("eval seed 0 runs scene seeds"), "{text}");
    }

    // ── metrics --predict warns of episodes recorded on scenes the bundle was trained on ──
    let demo_dir = lp.ws.dir.path().join("demos");
    std::fs::create_dir_all(&demo_dir).expect("demos folder");
    let mut trained_demo = None;
    for d in &demos {
        let name = d.path.file_name().expect("episode file name");
        std::fs::copy(&d.path, demo_dir.join(name)).expect("copy a demonstration");
        if !is_held_out(d) {
            trained_demo = d.path.file_stem().map(|s| s.to_string_lossy().into_owned());
        }
    }
    let (stderr, metrics_md) = lp.report(
        &[
            "metrics".as_ref(),
            "--episodes".as_ref(),
            demo_dir.as_os_str(),
            "--predict".as_ref(),
            b1.path.as_os_str(),
        ],
        "metrics-seen",
        "metrics.md",
    );
    let want = format!(
        "1 of 2 episodes were recorded on scenes their bundle was trained on ({}): their scores \
         are not on held-out demonstrations",
        trained_demo.expect("one demonstration trained on")
    );
    for text in [stderr.as_str(), metrics_md.as_str()] {
        assert!(text.contains(&want), "{want:?} in\n{text}");
    }

    // ── run the new deployed bundle ──
    assert_ok(&lp.script("run-new", RUN_NEW, None));
    let eps = store.episodes().expect("episodes");
    assert_eq!(eps.len(), 5);
    let (hash, driven) = episode_policy(&store, eps[4].id);
    let hash2 = sadp_policy::bundle_hash(&b2.path).expect("bundle hash");
    assert_ne!(hash1, hash2);
    assert_eq!(
        hash, hash2,
        "the last rollout ran the newly deployed bundle"
    );
    assert!(driven);
    let run = lp.ws.snapshot("run");
    assert!(run.contains("step 15/"), "{run}");
}
