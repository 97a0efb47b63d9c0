//! `sadp-tui setup`: installs the shipped assets where an installed `sadp-tui` finds them
//! ([`crate::assets`]): `policies/` and `models/text-encoder` are copied from a checkout (after
//! its `make setup`) into the data folder (or `--to DIR`, e.g. `<prefix>/share/sadp` for `make
//! install`), and `.venv` is linked to the checkout's Python environment (the sidecars' and the
//! trainer's interpreter, and libonnxruntime; a venv cannot be moved), `.venv-lerobot` likewise. Each asset is copied into
//! a temporary folder beside its place and renamed into it, so an interrupted setup leaves no
//! half-copied asset behind.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use indicatif::{ProgressBar, ProgressStyle};

use crate::assets::{LEROBOT_VENV, POLICIES, TEXT_ENCODER, VENV};
use crate::config::GlobalArgs;

/// Options of `sadp-tui setup`.
#[derive(Debug, clap::Args)]
pub(crate) struct SetupArgs {
    /// The checkout to take the assets from (after its `make setup`) [default: the first asset
    /// root that has them, e.g. the source tree this binary was built from].
    #[arg(long, value_name = "DIR")]
    pub(crate) from: Option<PathBuf>,
    /// Where to install them [default: the data folder, --store or $XDG_DATA_HOME/sadp].
    #[arg(long, value_name = "DIR")]
    pub(crate) to: Option<PathBuf>,
    /// Replace assets that are already installed.
    #[arg(long)]
    pub(crate) force: bool,
}

/// What happened to one asset.
#[derive(Debug, Clone, PartialEq, Eq)]
enum Outcome {
    Copied { files: u64, bytes: u64 },
    Linked,
    Kept,
    Missing,
}

pub(crate) fn run(global: &GlobalArgs, args: SetupArgs) -> Result<()> {
    let to = args.to.clone().unwrap_or_else(|| global.data_dir());
    let from = match &args.from {
        Some(dir) => dir.clone(),
        None => default_source(global, &to)?,
    };
    let from = from
        .canonicalize()
        .with_context(|| format!("--from {}", from.display()))?;
    if to.canonicalize().ok().as_ref() == Some(&from) {
        bail!(
            "--from and --to are the same folder ({}): nothing to install",
            from.display()
        );
    }
    if !from.join(POLICIES).is_dir() && !from.join(TEXT_ENCODER).is_dir() {
        bail!(
            "{} has neither {POLICIES}/ nor {TEXT_ENCODER}/ (run `make setup` there, or pass --from CHECKOUT)",
            from.display()
        );
    }
    std::fs::create_dir_all(&to).with_context(|| format!("creating {}", to.display()))?;
    for (rel, outcome) in install(&from, &to, args.force)? {
        let line = match outcome {
            Outcome::Copied { files, bytes } => {
                format!("copied {files} files ({:.1} MB)", bytes as f64 / 1e6)
            }
            Outcome::Linked => format!("linked to {}", from.join(rel).display()),
            Outcome::Kept => "already installed (--force replaces it)".into(),
            Outcome::Missing => format!("not in {}, skipped", from.display()),
        };
        println!("{}: {line}", to.join(rel).display());
    }
    Ok(())
}

/// The first asset root (not the destination) with policies/ or the text encoder.
fn default_source(global: &GlobalArgs, to: &Path) -> Result<PathBuf> {
    let assets = global.assets();
    let found = assets.roots().find(|root| {
        root.as_path() != to && (root.join(POLICIES).is_dir() || root.join(TEXT_ENCODER).is_dir())
    });
    match found {
        Some(root) => Ok(root.clone()),
        None => bail!(
            "no assets to install in {}: pass --from CHECKOUT (a clone after `make setup`)",
            assets.searched()
        ),
    }
}

/// Installs every asset of `from` into `to`.
fn install(from: &Path, to: &Path, force: bool) -> Result<Vec<(&'static str, Outcome)>> {
    let mut done = Vec::new();
    for rel in [POLICIES, TEXT_ENCODER] {
        done.push((rel, copy_asset(&from.join(rel), &to.join(rel), force)?));
    }
    done.push((VENV, link_venv(&from.join(VENV), &to.join(VENV), force)?));
    // sadp-lerobot (`export --lerobot`, `import lerobot`) lives in a venv of its own.
    let (src, dst) = (from.join(LEROBOT_VENV), to.join(LEROBOT_VENV));
    done.push((LEROBOT_VENV, link_venv(&src, &dst, force)?));
    Ok(done)
}

/// Copies the folder `src` to `dst` through a temporary sibling and a rename.
fn copy_asset(src: &Path, dst: &Path, force: bool) -> Result<Outcome> {
    if !src.is_dir() {
        return Ok(Outcome::Missing);
    }
    if dst.exists() && !force {
        return Ok(Outcome::Kept);
    }
    let files = walk(src)?;
    let bytes: u64 = files.iter().map(|(_, len)| len).sum();
    let parent = dst
        .parent()
        .context("the destination has no parent folder")?;
    std::fs::create_dir_all(parent).with_context(|| format!("creating {}", parent.display()))?;
    let name = dst.file_name().map(|n| n.to_string_lossy().into_owned());
    let tmp = parent.join(format!(
        ".{}.setup-{}",
        name.unwrap_or_default(),
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&tmp);
    let bar = ProgressBar::new(bytes).with_style(
        ProgressStyle::with_template("{msg} {bar:30} {bytes}/{total_bytes} {eta}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar.set_message(dst.display().to_string());
    for (rel, len) in &files {
        let (from, into) = (src.join(rel), tmp.join(rel));
        if let Some(dir) = into.parent() {
            std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        }
        std::fs::copy(&from, &into)
            .with_context(|| format!("copying {} to {}", from.display(), into.display()))?;
        bar.inc(*len);
    }
    bar.finish_and_clear();
    if dst.exists() {
        std::fs::remove_dir_all(dst).with_context(|| format!("replacing {}", dst.display()))?;
    }
    std::fs::rename(&tmp, dst)
        .with_context(|| format!("moving {} to {}", tmp.display(), dst.display()))?;
    Ok(Outcome::Copied {
        files: files.len() as u64,
        bytes,
    })
}

/// Every file under `root` (relative path, length), following no symlinks out of it.
fn walk(root: &Path) -> Result<Vec<(PathBuf, u64)>> {
    let mut out = Vec::new();
    let mut stack = vec![PathBuf::new()];
    while let Some(rel) = stack.pop() {
        let dir = root.join(&rel);
        let entries =
            std::fs::read_dir(&dir).with_context(|| format!("reading {}", dir.display()))?;
        for e in entries {
            let e = e.with_context(|| format!("reading {}", dir.display()))?;
            let meta = std::fs::metadata(e.path())
                .with_context(|| format!("reading {}", e.path().display()))?;
            let rel = rel.join(e.file_name());
            if meta.is_dir() {
                stack.push(rel);
            } else {
                out.push((rel, meta.len()));
            }
        }
    }
    out.sort();
    Ok(out)
}

/// Links `dst` to the checkout's venv `src` (absolute), replacing an older link with `force`.
fn link_venv(src: &Path, dst: &Path, force: bool) -> Result<Outcome> {
    if !src.join("bin/python").exists() {
        return Ok(Outcome::Missing);
    }
    let target = src
        .canonicalize()
        .with_context(|| format!("resolving {}", src.display()))?;
    if dst.symlink_metadata().is_ok() {
        if !force {
            return Ok(Outcome::Kept);
        }
        let is_link = dst
            .symlink_metadata()
            .is_ok_and(|m| m.file_type().is_symlink());
        if !is_link {
            bail!(
                "{} is a folder, not a link: remove it by hand to link the checkout's venv",
                dst.display()
            );
        }
        std::fs::remove_file(dst).with_context(|| format!("replacing {}", dst.display()))?;
    }
    std::os::unix::fs::symlink(&target, dst)
        .with_context(|| format!("linking {} to {}", dst.display(), target.display()))?;
    Ok(Outcome::Linked)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::assets::Assets;

    fn write(path: &Path, text: &str) {
        std::fs::create_dir_all(path.parent().expect("parent")).expect("mkdir");
        std::fs::write(path, text).expect("write");
    }

    /// A checkout after `make setup`: two bundles, the text encoder, a venv.
    fn checkout(root: &Path) {
        write(&root.join("policies/open_drawer/policy.json"), "{\"a\":1}");
        write(&root.join("policies/default/policy.json"), "{\"b\":2}");
        write(&root.join("models/text-encoder/encoder.json"), "{}");
        write(&root.join("models/text-encoder/model.onnx"), "graph");
        write(&root.join(".venv/bin/python"), "#!/bin/sh\n");
        write(&root.join(".venv/bin/sadp-train"), "#!/bin/sh\n");
        write(&root.join(".venv-lerobot/bin/python"), "#!/bin/sh\n");
        write(&root.join(".venv-lerobot/bin/sadp-lerobot"), "#!/bin/sh\n");
    }

    #[test]
    fn installs_the_assets_where_an_installed_binary_finds_them() -> Result<()> {
        let t = tempfile::tempdir()?;
        let (src, data) = (t.path().join("checkout"), t.path().join("data"));
        checkout(&src);
        let done = install(&src, &data, false)?;
        assert_eq!(
            done,
            vec![
                (
                    POLICIES,
                    Outcome::Copied {
                        files: 2,
                        bytes: 14
                    }
                ),
                (TEXT_ENCODER, Outcome::Copied { files: 2, bytes: 7 }),
                (VENV, Outcome::Linked),
                (LEROBOT_VENV, Outcome::Linked),
            ]
        );
        assert_eq!(
            std::fs::read_to_string(data.join("policies/open_drawer/policy.json"))?,
            "{\"a\":1}"
        );
        assert_eq!(
            data.join(".venv").canonicalize()?,
            src.join(".venv").canonicalize()?
        );
        // No temporary folder is left beside the assets.
        let names: Vec<String> = std::fs::read_dir(&data)?
            .flatten()
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .collect();
        assert!(names.iter().all(|n| !n.contains(".setup-")), "{names:?}");
        // A binary whose only root is the data folder now finds every asset there.
        let assets = Assets::with_roots(None, None, None, &data);
        assert_eq!(assets.policies(), data.join("policies"));
        assert_eq!(assets.text_encoder()?, data.join("models/text-encoder"));
        assert_eq!(assets.sadp_train(), data.join(".venv/bin/sadp-train"));
        assert_eq!(
            assets.sadp_lerobot(),
            data.join(".venv-lerobot/bin/sadp-lerobot")
        );
        Ok(())
    }

    #[test]
    fn keeps_installed_assets_unless_forced() -> Result<()> {
        let t = tempfile::tempdir()?;
        let (src, data) = (t.path().join("checkout"), t.path().join("data"));
        checkout(&src);
        install(&src, &data, false)?;
        write(&src.join("policies/open_drawer/policy.json"), "{\"a\":2}");
        let again = install(&src, &data, false)?;
        assert!(again.iter().all(|(_, o)| *o == Outcome::Kept), "{again:?}");
        assert_eq!(
            std::fs::read_to_string(data.join("policies/open_drawer/policy.json"))?,
            "{\"a\":1}"
        );
        let forced = install(&src, &data, true)?;
        assert_eq!(forced[2], (VENV, Outcome::Linked));
        assert_eq!(
            std::fs::read_to_string(data.join("policies/open_drawer/policy.json"))?,
            "{\"a\":2}"
        );
        Ok(())
    }

    #[test]
    fn a_source_without_assets_is_one_line() {
        let t = tempfile::tempdir().expect("tmp");
        let empty = t.path().join("empty");
        std::fs::create_dir_all(&empty).expect("mkdir");
        let global =
            crate::config::tests::global(&["--store".as_ref(), t.path().join("data").as_os_str()]);
        let err = run(
            &global,
            SetupArgs {
                from: Some(empty.clone()),
                to: None,
                force: false,
            },
        )
        .map(|_| ())
        .map_err(|e| format!("{e:#}"))
        .unwrap_err();
        assert!(
            err.contains("neither policies/") && err.contains("make setup"),
            "{err}"
        );
        assert!(!err.contains('\n'), "{err}");
    }
}
