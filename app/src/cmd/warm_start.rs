//! Warm start of `sadp-tui train`: a training set of one task starts from that task's bundle
//! (`sadp-train fit --init DIR`): the bundle `crate::policy_choice` picks for the task (the global
//! `--policy`, the one deployed for it, `policies/<task>`; never the multi-task fallback), of the
//! same variant, with a `weights.safetensors`. Otherwise training starts from random weights and
//! says why.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use sadp_core::TaskId;

use crate::policy_choice::{Origin, PolicySource, choose};

/// The `episodes` entries of a training set's manifest.json (none when it lists none).
pub(super) fn manifest_episodes(dataset: &Path) -> Result<Vec<serde_json::Value>> {
    let path = dataset.join("manifest.json");
    let text = std::fs::read_to_string(&path)
        .with_context(|| format!("cannot read {}", path.display()))?;
    let mut manifest: serde_json::Value = serde_json::from_str(&text)
        .with_context(|| format!("{}: not valid JSON", path.display()))?;
    Ok(
        match manifest.get_mut("episodes").map(serde_json::Value::take) {
            Some(serde_json::Value::Array(eps)) => eps,
            _ => Vec::new(),
        },
    )
}

/// The tasks (scenes) of the manifest's episodes, sorted, each once.
pub(super) fn manifest_tasks(dataset: &Path) -> Result<Vec<String>> {
    let mut tasks: Vec<String> = manifest_episodes(dataset)?
        .iter()
        .filter_map(|e| e.get("task")?.as_str().map(str::to_owned))
        .collect();
    tasks.sort();
    tasks.dedup();
    Ok(tasks)
}

/// The bundle to warm-start a run of `variant` on a set of `tasks` from, or why training
/// starts from random weights.
/// `source`: where bundles come from (None: `--no-policy`).
pub(super) fn warm_start(
    source: Option<&PolicySource>,
    tasks: &[String],
    variant: &str,
) -> Result<PathBuf, String> {
    let [task] = tasks else {
        return Err(format!(
            "the training set holds {} tasks ({}), not one",
            tasks.len(),
            tasks.join(", ")
        ));
    };
    let task: TaskId = task.parse().map_err(|e| format!("{e}"))?;
    let source = source.ok_or_else(|| "--no-policy".to_owned())?;
    let choice = choose(source, task).map_err(|e| format!("{e:#}"))?;
    if choice.origin == Origin::Fallback {
        return Err(format!(
            "no bundle deployed or shipped for {task} (only the multi-task {})",
            choice.dir.display()
        ));
    }
    let dir = choice.dir.clone();
    if !dir.join("weights.safetensors").is_file() {
        return Err(format!(
            "{} ({}) has no weights.safetensors",
            dir.display(),
            choice.label()
        ));
    }
    let trained = std::fs::read_to_string(dir.join("policy.json"))
        .ok()
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
        .and_then(|v| v.get("variant")?.as_str().map(str::to_owned));
    match trained {
        Some(v) if v == variant => Ok(dir),
        Some(v) => Err(format!(
            "{} is variant {v}, this run trains {variant}",
            dir.display()
        )),
        None => Err(format!(
            "{} names no variant",
            dir.join("policy.json").display()
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use sadp_sessions::Store;

    fn source(tmp: &Path, explicit: Option<PathBuf>) -> PolicySource {
        PolicySource {
            explicit,
            data_dir: tmp.join("data"),
            root: tmp.join("policies"),
        }
    }

    /// A bundle folder of `variant`, with or without weights.
    fn bundle(dir: &Path, variant: &str, weights: bool) {
        std::fs::create_dir_all(dir).unwrap();
        std::fs::write(
            dir.join("policy.json"),
            serde_json::json!({ "variant": variant }).to_string(),
        )
        .unwrap();
        if weights {
            std::fs::write(dir.join("weights.safetensors"), b"w").unwrap();
        }
    }

    #[test]
    fn the_tasks_bundle_with_weights_and_the_same_variant_is_the_warm_start() {
        let dir = tempfile::tempdir().unwrap();
        let (data, b1) = (dir.path().join("data"), dir.path().join("b1"));
        bundle(&b1, "sadp", true);
        let one = ["open_drawer".to_owned()];
        // The bundle deployed for the task (the store records its tasks).
        let store = Store::open(&data).unwrap();
        store
            .register_bundle("b1", &b1, &serde_json::json!({ "tasks": ["open_drawer"] }))
            .unwrap();
        store.deploy_bundle("b1").unwrap();
        let src = source(dir.path(), None);
        let got = warm_start(Some(&src), &one, "sadp");
        assert_eq!(got, Ok(b1.canonicalize().unwrap()));
        // Another variant; not one task; --no-policy.
        let err = warm_start(Some(&src), &one, "sg_index").unwrap_err();
        assert!(
            err.contains("variant sadp, this run trains sg_index"),
            "{err}"
        );
        let err = warm_start(Some(&src), &["a".into(), "b".into()], "sadp").unwrap_err();
        assert!(err.contains("2 tasks (a, b)"), "{err}");
        assert_eq!(warm_start(None, &one, "sadp"), Err("--no-policy".into()));
        // Another task: nothing for it, then only the multi-task fallback — never a warm start;
        // then its shipped bundle.
        let drawer = ["close_drawer".to_owned()];
        let err = warm_start(Some(&src), &drawer, "sadp").unwrap_err();
        assert!(err.contains("no policy bundle for close_drawer"), "{err}");
        bundle(&dir.path().join("policies/default"), "sadp", true);
        let err = warm_start(Some(&src), &drawer, "sadp").unwrap_err();
        assert!(err.contains("only the multi-task"), "{err}");
        let own = dir.path().join("policies/close_drawer");
        bundle(&own, "sadp", true);
        assert_eq!(warm_start(Some(&src), &drawer, "sadp"), Ok(own));
        // An explicit --policy without weights: from scratch, saying so.
        let b2 = dir.path().join("b2");
        bundle(&b2, "sadp", false);
        let err = warm_start(Some(&source(dir.path(), Some(b2))), &one, "sadp").unwrap_err();
        assert!(err.contains("has no weights.safetensors"), "{err}");
    }

    #[test]
    fn manifest_tasks_are_read_once_each() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(
            dir.path().join("manifest.json"),
            r#"{"episodes":[{"task":"open_drawer"},{"task":"close_drawer"},{"task":"open_drawer"}]}"#,
        )
        .unwrap();
        assert_eq!(
            manifest_tasks(dir.path()).unwrap(),
            ["close_drawer", "open_drawer"]
        );
    }
}
