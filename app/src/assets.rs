//! Where the shipped assets are: the policy bundles (`policies/`), the text encoder
//! (`models/text-encoder`), the Python interpreter of the sidecars and the trainer (`.venv`),
//! and libonnxruntime (the venv's onnxruntime wheel). Each is looked up in the asset roots, in
//! this order, and the first root that has it wins:
//!
//! 1. `--assets DIR` (or `$SADP_ASSETS`);
//! 2. the install prefix beside the executable, `<exe>/../share/sadp` (`make install`);
//! 3. the source tree the binary was built from (a checkout's `cargo build` / `cargo install
//!    --path app`), while it exists;
//! 4. the data folder (`--store`, default `$XDG_DATA_HOME/sadp`), which `sadp-tui setup` fills.
//!
//! Never the working directory, and never a search upward from it. `$SADP_PYTHON` and
//! `$ORT_DYLIB_PATH` name the interpreter and the library directly and win over every root.

use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use anyhow::{Result, bail};

/// The bundles' folder inside a root: one bundle per task plus the multi-task `default`.
pub(crate) const POLICIES: &str = "policies";
/// The text encoder's folder inside a root (made by `make setup`).
pub(crate) const TEXT_ENCODER: &str = "models/text-encoder";
/// The Python environment inside a root (`make setup`; `sadp-tui setup` links it).
pub(crate) const VENV: &str = ".venv";
/// The LeRobot venv inside a root (`make setup`): lerobot-dataset's pins conflict with `.venv`'s.
pub(crate) const LEROBOT_VENV: &str = ".venv-lerobot";
/// Environment variable of `--assets`.
pub(crate) const ASSETS_ENV: &str = "SADP_ASSETS";

/// Why a root is searched.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum RootKind {
    /// `--assets` / `$SADP_ASSETS`.
    Flag,
    /// `<exe>/../share/sadp`.
    Install,
    /// The source tree the binary was built from.
    Source,
    /// The data folder.
    Data,
}

impl RootKind {
    fn name(self) -> &'static str {
        match self {
            RootKind::Flag => "--assets",
            RootKind::Install => "install prefix",
            RootKind::Source => "source tree",
            RootKind::Data => "data folder",
        }
    }
}

/// The asset roots of this process, in lookup order.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Assets {
    roots: Vec<(RootKind, PathBuf)>,
}

impl Assets {
    /// The roots for `--assets` (`flag`) and the data folder `data_dir`, with the executable's
    /// install prefix and the source tree it was built from in between.
    pub(crate) fn locate(flag: Option<&Path>, data_dir: &Path) -> Self {
        let exe = std::env::current_exe().ok();
        let install = exe
            .as_deref()
            .and_then(Path::parent)
            .and_then(Path::parent)
            .map(|prefix| prefix.join("share/sadp"));
        let source = Path::new(env!("CARGO_MANIFEST_DIR")).parent();
        Self::with_roots(flag, install.as_deref(), source, data_dir)
    }

    /// The roots in lookup order (missing folders are kept: they are named in errors).
    pub(crate) fn with_roots(
        flag: Option<&Path>,
        install: Option<&Path>,
        source: Option<&Path>,
        data_dir: &Path,
    ) -> Self {
        let mut roots = Vec::new();
        let candidates = [
            (RootKind::Flag, flag),
            (RootKind::Install, install),
            (RootKind::Source, source),
            (RootKind::Data, Some(data_dir)),
        ];
        for (kind, dir) in candidates {
            if let Some(dir) = dir {
                roots.push((kind, dir.to_path_buf()));
            }
        }
        Self { roots }
    }

    /// The first root holding `rel` (a file or a folder).
    fn find(&self, rel: &str) -> Option<PathBuf> {
        self.roots
            .iter()
            .map(|(_, root)| root.join(rel))
            .find(|p| p.exists())
    }

    /// The roots, in lookup order.
    pub(crate) fn roots(&self) -> impl Iterator<Item = &PathBuf> {
        self.roots.iter().map(|(_, root)| root)
    }

    /// One line naming the roots searched, for errors.
    pub(crate) fn searched(&self) -> String {
        self.roots
            .iter()
            .map(|(kind, root)| format!("{} ({})", root.display(), kind.name()))
            .collect::<Vec<_>>()
            .join(", ")
    }

    /// The shipped bundles' folder: the first root's `policies/`; with none anywhere, the data
    /// folder's (empty: the bundle choice then says which bundles exist, none).
    pub(crate) fn policies(&self) -> PathBuf {
        self.find(POLICIES).unwrap_or_else(|| {
            let data = self
                .roots
                .last()
                .map(|(_, r)| r.clone())
                .unwrap_or_default();
            data.join(POLICIES)
        })
    }

    /// The text encoder's folder (the first root with `models/text-encoder/encoder.json`).
    pub(crate) fn text_encoder(&self) -> Result<PathBuf> {
        match self.find(&format!("{TEXT_ENCODER}/encoder.json")) {
            Some(json) => Ok(json.parent().map(Path::to_path_buf).unwrap_or(json)),
            None => bail!(
                "no text encoder ({TEXT_ENCODER}/encoder.json) in {}: run `make setup` in a \
                 checkout, then `sadp-tui setup`, or pass --assets DIR",
                self.searched()
            ),
        }
    }

    /// The sidecars' interpreter: `$SADP_PYTHON`, else the first root's `.venv/bin/python`, else
    /// `python3` on PATH.
    pub(crate) fn python(&self) -> PathBuf {
        self.python_with(std::env::var_os(sadp_perception::calibration::PYTHON_ENV))
    }

    fn python_with(&self, var: Option<OsString>) -> PathBuf {
        var.filter(|v| !v.is_empty())
            .map(PathBuf::from)
            .or_else(|| self.find(&format!("{VENV}/bin/python")))
            .unwrap_or_else(|| PathBuf::from("python3"))
    }

    /// The trainer: the first root's `.venv/bin/sadp-train`, else `sadp-train` on PATH.
    pub(crate) fn sadp_train(&self) -> PathBuf {
        self.find(&format!("{VENV}/bin/sadp-train"))
            .unwrap_or_else(|| PathBuf::from("sadp-train"))
    }

    /// LeRobot's dataset API (`sadp-tui export --lerobot`, `import lerobot`): the first root's
    /// `.venv-lerobot/bin/sadp-lerobot` (a venv of its own, `make setup`), else PATH.
    pub(crate) fn sadp_lerobot(&self) -> PathBuf {
        self.find(&format!("{LEROBOT_VENV}/bin/sadp-lerobot"))
            .unwrap_or_else(|| PathBuf::from("sadp-lerobot"))
    }

    /// libonnxruntime: `$ORT_DYLIB_PATH`, else the onnxruntime wheel in the first root's
    /// `.venv`; None leaves the error to the runtime (which names the variable to set).
    pub(crate) fn ort_dylib(&self) -> Option<PathBuf> {
        self.ort_dylib_with(std::env::var_os(sadp_policy::ORT_DYLIB_ENV))
    }

    fn ort_dylib_with(&self, var: Option<OsString>) -> Option<PathBuf> {
        var.filter(|v| !v.is_empty())
            .map(PathBuf::from)
            .or_else(|| {
                self.roots
                    .iter()
                    .find_map(|(_, root)| sadp_policy::venv_dylib(root))
            })
    }
}

static CURRENT: OnceLock<Assets> = OnceLock::new();

/// Sets this process's asset roots (once, from the command line, before any worker starts).
pub(crate) fn init(assets: Assets) {
    let _ = CURRENT.set(assets);
}

/// This process's asset roots ([`init`]; without it, no `--assets` and the default data folder).
pub(crate) fn current() -> &'static Assets {
    CURRENT.get_or_init(|| Assets::locate(None, &crate::config::default_data_dir()))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn touch(path: &Path) {
        std::fs::create_dir_all(path.parent().expect("parent")).expect("mkdir");
        std::fs::write(path, b"{}").expect("write");
    }

    #[test]
    fn the_first_root_holding_an_asset_wins_and_the_working_directory_is_never_searched()
    -> Result<()> {
        let t = tempfile::tempdir()?;
        let (flag, install, source, data) = (
            t.path().join("flag"),
            t.path().join("prefix/share/sadp"),
            t.path().join("src"),
            t.path().join("data"),
        );
        let assets = Assets::with_roots(Some(&flag), Some(&install), Some(&source), &data);
        // Nothing anywhere: the policies fall back to the data folder's, the encoder is an
        // error naming every root.
        assert_eq!(assets.policies(), data.join("policies"));
        let err = format!("{:#}", assets.text_encoder().unwrap_err());
        for root in [&flag, &install, &source, &data] {
            assert!(err.contains(&root.display().to_string()), "{err}");
        }
        assert!(err.contains("sadp-tui setup"), "{err}");
        // The data folder has them (sadp-tui setup), the source tree too: the source tree wins.
        touch(&data.join("models/text-encoder/encoder.json"));
        std::fs::create_dir_all(data.join("policies"))?;
        assert_eq!(assets.text_encoder()?, data.join("models/text-encoder"));
        touch(&source.join("models/text-encoder/encoder.json"));
        std::fs::create_dir_all(source.join("policies"))?;
        assert_eq!(assets.text_encoder()?, source.join("models/text-encoder"));
        assert_eq!(assets.policies(), source.join("policies"));
        // The install prefix wins over both, the flag over everything.
        std::fs::create_dir_all(install.join("policies"))?;
        assert_eq!(assets.policies(), install.join("policies"));
        std::fs::create_dir_all(flag.join("policies"))?;
        assert_eq!(assets.policies(), flag.join("policies"));
        // The trainer and the interpreter come from a root's .venv, else PATH.
        assert_eq!(assets.sadp_train(), PathBuf::from("sadp-train"));
        touch(&data.join(".venv/bin/sadp-train"));
        assert_eq!(assets.sadp_train(), data.join(".venv/bin/sadp-train"));
        // A working directory full of assets changes nothing.
        let cwd = std::env::current_dir()?;
        assert!(
            !assets.policies().starts_with(&cwd) && !assets.text_encoder()?.starts_with(&cwd),
            "the working directory is not a root"
        );
        Ok(())
    }

    #[test]
    fn the_libonnxruntime_of_a_roots_venv_is_found() -> Result<()> {
        let t = tempfile::tempdir()?;
        let capi = t
            .path()
            .join("data/.venv/lib/python3.11/site-packages/onnxruntime/capi");
        touch(&capi.join("libonnxruntime.so.1.31.1"));
        let assets = Assets::with_roots(None, None, None, &t.path().join("data"));
        assert_eq!(
            assets.ort_dylib_with(None),
            Some(capi.join("libonnxruntime.so.1.31.1"))
        );
        // The variable wins; an empty one counts as unset.
        assert_eq!(
            assets.ort_dylib_with(Some("/opt/ort/libonnxruntime.so".into())),
            Some(PathBuf::from("/opt/ort/libonnxruntime.so"))
        );
        assert_eq!(
            assets.ort_dylib_with(Some("".into())),
            Some(capi.join("libonnxruntime.so.1.31.1"))
        );
        // The interpreter likewise: $SADP_PYTHON, the venv's, python3.
        assert_eq!(assets.python_with(None), PathBuf::from("python3"));
        touch(&t.path().join("data/.venv/bin/python"));
        assert_eq!(
            assets.python_with(None),
            t.path().join("data/.venv/bin/python")
        );
        assert_eq!(
            assets.python_with(Some("/usr/bin/python3.12".into())),
            PathBuf::from("/usr/bin/python3.12")
        );
        Ok(())
    }
}
