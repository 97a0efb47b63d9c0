//! The one piece of file I/O the domain crates share: replacing a file atomically, so that a
//! crash or a full disk leaves either the old file or the new one, never a torn mix.

use std::fs::File;
use std::io::Write;
use std::path::Path;

/// Writes `bytes` to `path` atomically: a temporary file beside it (`.<name>.tmp-<pid>`),
/// `fsync`, rename over `path`, then `fsync` of the folder so the rename itself survives a
/// power cut. On any error the temporary file is removed and `path` is left as it was.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let name = path.file_name().ok_or_else(|| {
        std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            format!("{} names no file", path.display()),
        )
    })?;
    let tmp = dir.join(format!(
        ".{}.tmp-{}",
        name.to_string_lossy(),
        std::process::id()
    ));
    let result = (|| {
        let mut file = File::create(&tmp)?;
        file.write_all(bytes)?;
        file.sync_all()?;
        drop(file);
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result?;
    sync_dir(dir)
}

/// `fsync` of a folder: makes the creation, rename or removal of its entries durable.
pub fn sync_dir(dir: &Path) -> std::io::Result<()> {
    File::open(dir)?.sync_all()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn leftovers(dir: &Path) -> Vec<String> {
        std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| n.contains(".tmp-"))
            .collect()
    }

    #[test]
    fn write_atomic_replaces_the_file_and_leaves_no_temporary() {
        let dir = std::env::temp_dir().join(format!("sadp-durable-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("extrinsic.json");
        write_atomic(&path, b"old").unwrap();
        write_atomic(&path, b"new contents").unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"new contents");
        assert!(leftovers(&dir).is_empty(), "{:?}", leftovers(&dir));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_failed_write_atomic_keeps_the_old_target_and_removes_its_temporary() {
        let dir = std::env::temp_dir().join(format!("sadp-durable-dir-{}", std::process::id()));
        let target = dir.join("manifest.json");
        std::fs::create_dir_all(target.join("occupied")).unwrap();
        // A non-empty folder cannot be replaced by a file: the rename fails.
        let err = write_atomic(&target, b"x").unwrap_err();
        assert!(target.join("occupied").is_dir(), "{err}");
        assert!(leftovers(&dir).is_empty(), "{:?}", leftovers(&dir));
        let err = write_atomic(&dir.join("missing/manifest.json"), b"x").unwrap_err();
        assert_eq!(err.kind(), std::io::ErrorKind::NotFound, "{err}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
