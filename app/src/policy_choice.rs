//! Which policy bundle runs a task (README "Which bundle runs"): an explicit `--policy DIR`
//! wins; else the bundle deployed in the store when it was trained for the task (or does not
//! say which tasks it was trained for); else the shipped `policies/<task>`; else the
//! multi-task `policies/default`, with a visible line; else a one-line error listing the
//! bundles that exist. The choice is made once the task is known (after planning, or per
//! `--task`), off the UI thread.

use std::path::{Path, PathBuf};

use anyhow::{Result, bail};
use sadp_core::TaskId;

/// Where bundles come from: the command line, the store and the shipped folder.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct PolicySource {
    /// `--policy DIR` (or `$SADP_POLICY`): used for every task.
    pub(crate) explicit: Option<PathBuf>,
    /// The data folder whose store may have a deployed bundle.
    pub(crate) data_dir: PathBuf,
    /// The shipped bundles' folder (the assets' `policies/`, [`crate::assets`]): one per task
    /// (`policies/<task>`), plus the multi-task `policies/default`, the fallback for a task
    /// without a bundle of its own.
    pub(crate) root: PathBuf,
}

/// Why a bundle was chosen.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum Origin {
    /// `--policy DIR`.
    Explicit,
    /// Deployed in the store; `tasks_known`: its provenance lists the tasks it was trained on.
    Deployed { id: String, tasks_known: bool },
    /// `policies/<task>`.
    Shipped,
    /// `policies/default`, the multi-task fallback.
    Fallback,
}

/// The bundle chosen for a task.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Choice {
    pub(crate) dir: PathBuf,
    pub(crate) origin: Origin,
}

impl Choice {
    /// A short label for the rollout pane and reports: where the bundle came from.
    /// A shipped bundle is named inside its asset root (`policies/<name>`), wherever that is.
    pub(crate) fn label(&self) -> String {
        let dir = self.dir.display();
        match &self.origin {
            Origin::Explicit => format!("{dir} (--policy)"),
            Origin::Deployed { id, .. } => format!("deployed {id}"),
            Origin::Shipped => shipped_name(&self.dir),
            Origin::Fallback => format!("{} (multi-task fallback)", shipped_name(&self.dir)),
        }
    }

    /// A line the operator should see about this choice (None when it is the expected one).
    pub(crate) fn note(&self, task: TaskId) -> Option<String> {
        match &self.origin {
            Origin::Fallback => Some(format!(
                "no bundle for {task} ({}): running the multi-task fallback {}",
                self.dir.with_file_name(task.name()).display(),
                self.dir.display()
            )),
            Origin::Deployed {
                id,
                tasks_known: false,
            } => Some(format!(
                "the deployed bundle {id} does not record its tasks: running it for {task}"
            )),
            _ => None,
        }
    }
}

/// The bundle deployed in the store and the tasks it was trained on (provenance `tasks`, which
/// `sadp-tui train` records). No store, or nothing deployed: None. A store that cannot be read
/// is left to the store worker to report.
fn deployed(data_dir: &Path) -> Option<(String, PathBuf, Option<Vec<String>>)> {
    if !data_dir.join(sadp_sessions::STORE_FILE).is_file() {
        return None;
    }
    let store = sadp_sessions::Store::open(data_dir).ok()?;
    let b = store.deployed_bundle().ok().flatten()?;
    let tasks = b.provenance.get("tasks").and_then(|t| {
        t.as_array().map(|a| {
            a.iter()
                .filter_map(|s| s.as_str().map(str::to_owned))
                .collect()
        })
    });
    Some((b.id, b.path, tasks))
}

/// A shipped bundle's name inside its asset root: `policies/<folder>`.
fn shipped_name(dir: &Path) -> String {
    let name = dir.file_name().unwrap_or_default().to_string_lossy();
    format!("{}/{name}", crate::assets::POLICIES)
}

fn is_bundle(dir: &Path) -> bool {
    dir.join("policy.json").is_file()
}

/// The bundle folders under `root` (those holding a policy.json), sorted.
pub(crate) fn shipped_bundles(root: &Path) -> Vec<PathBuf> {
    let mut dirs: Vec<PathBuf> = std::fs::read_dir(root)
        .map(|rd| {
            rd.filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| is_bundle(p))
                .collect()
        })
        .unwrap_or_default();
    dirs.sort();
    dirs
}

/// One line naming every bundle there is: the shipped folders and the deployed one.
pub(crate) fn bundles_line(source: &PolicySource) -> String {
    let mut names: Vec<String> = shipped_bundles(&source.root)
        .iter()
        .map(|p| shipped_name(p))
        .collect();
    if let Some((id, _, tasks)) = deployed(&source.data_dir) {
        names.push(match tasks {
            Some(t) => format!("deployed {id} (for {})", t.join(", ")),
            None => format!("deployed {id}"),
        });
    }
    if names.is_empty() {
        format!(
            "none (no {} folder with a policy.json)",
            source.root.display()
        )
    } else {
        names.join(", ")
    }
}

/// The bundle for `task` (see the module doc for the order).
pub(crate) fn choose(source: &PolicySource, task: TaskId) -> Result<Choice> {
    if let Some(dir) = &source.explicit {
        return Ok(Choice {
            dir: dir.clone(),
            origin: Origin::Explicit,
        });
    }
    if let Some((id, dir, tasks)) = deployed(&source.data_dir) {
        let fits = tasks
            .as_ref()
            .is_none_or(|t| t.iter().any(|n| n == task.name()));
        if fits {
            return Ok(Choice {
                dir,
                origin: Origin::Deployed {
                    id,
                    tasks_known: tasks.is_some(),
                },
            });
        }
    }
    let own = source.root.join(task.name());
    if is_bundle(&own) {
        return Ok(Choice {
            dir: own,
            origin: Origin::Shipped,
        });
    }
    let fallback = source.root.join("default");
    if is_bundle(&fallback) {
        return Ok(Choice {
            dir: fallback,
            origin: Origin::Fallback,
        });
    }
    bail!(
        "no policy bundle for {task}: none deployed for it, no {}, no {} (in {}); bundles: {} \
         (pass --policy DIR)",
        shipped_name(&own),
        shipped_name(&fallback),
        source.root.display(),
        bundles_line(source)
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bundle(dir: &Path) {
        std::fs::create_dir_all(dir).unwrap();
        std::fs::write(dir.join("policy.json"), b"{}").unwrap();
    }

    fn source(tmp: &Path) -> PolicySource {
        PolicySource {
            explicit: None,
            data_dir: tmp.join("data"),
            root: tmp.join("policies"),
        }
    }

    fn deploy(tmp: &Path, id: &str, tasks: Option<&[&str]>) -> PathBuf {
        let dir = tmp.join(id);
        bundle(&dir);
        let store = sadp_sessions::Store::open(&tmp.join("data")).unwrap();
        let provenance = match tasks {
            Some(t) => serde_json::json!({ "tasks": t }),
            None => serde_json::json!({}),
        };
        store.register_bundle(id, &dir, &provenance).unwrap();
        store.deploy_bundle(id).unwrap();
        dir.canonicalize().unwrap()
    }

    #[test]
    fn the_order_is_explicit_deployed_own_fallback() {
        let tmp = tempfile::tempdir().unwrap();
        let t = tmp.path();
        let (drawer, rubbish) = (TaskId::OpenDrawer, TaskId::PutRubbishInBin);
        let src = source(t);
        // Nothing anywhere: one line naming what is missing and what exists.
        let err = format!("{:#}", choose(&src, drawer).unwrap_err());
        assert!(!err.contains('\n'));
        assert!(
            err.contains("no policy bundle for open_drawer") && err.contains("bundles: none"),
            "{err}"
        );
        // Only another task's bundle: listed.
        bundle(&t.join("policies/close_drawer"));
        let err = format!("{:#}", choose(&src, drawer).unwrap_err());
        assert!(err.contains("policies/close_drawer"), "{err}");
        // The multi-task fallback, with a visible note.
        bundle(&t.join("policies/default"));
        let c = choose(&src, drawer).unwrap();
        assert_eq!(
            (c.dir.clone(), c.origin.clone()),
            (t.join("policies/default"), Origin::Fallback)
        );
        let note = c.note(drawer).unwrap();
        assert!(note.contains("multi-task fallback"), "{note}");
        // The note names the missing bundle's full path; the label is root-relative.
        let own = t.join("policies/open_drawer").display().to_string();
        assert!(note.contains(&own), "{note}");
        assert_eq!(c.label(), "policies/default (multi-task fallback)");
        // The task's own shipped bundle beats the fallback.
        bundle(&t.join("policies/open_drawer"));
        let c = choose(&src, drawer).unwrap();
        assert_eq!(
            (c.dir.clone(), c.origin.clone()),
            (t.join("policies/open_drawer"), Origin::Shipped)
        );
        assert_eq!(c.note(drawer), None);
        assert_eq!(c.label(), "policies/open_drawer");
        // A deployed bundle trained on the task beats the shipped one; for another task it
        // does not apply.
        let b1 = deploy(t, "b1", Some(&["open_drawer"]));
        let c = choose(&src, drawer).unwrap();
        assert_eq!(c.dir, b1);
        assert_eq!(
            c.origin,
            Origin::Deployed {
                id: "b1".into(),
                tasks_known: true
            }
        );
        assert_eq!(choose(&src, rubbish).unwrap().origin, Origin::Fallback);
        assert!(bundles_line(&src).contains("deployed b1 (for open_drawer)"));
        // A deployed bundle that does not record its tasks keeps the old rule, and says so.
        let b2 = deploy(t, "b2", None);
        let c = choose(&src, rubbish).unwrap();
        assert_eq!(c.dir, b2);
        assert!(
            c.note(rubbish)
                .unwrap()
                .contains("does not record its tasks")
        );
        // --policy wins over everything.
        let explicit = PolicySource {
            explicit: Some("elsewhere".into()),
            ..src
        };
        let c = choose(&explicit, drawer).unwrap();
        assert_eq!(
            (c.dir, c.origin),
            (PathBuf::from("elsewhere"), Origin::Explicit)
        );
        // Choosing never creates a store.
        let fresh = source(&t.join("fresh"));
        let _ = choose(&fresh, drawer);
        assert!(!fresh.data_dir.exists());
    }
}
