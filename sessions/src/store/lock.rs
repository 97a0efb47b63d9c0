//! One writer per data folder: a process that registers episodes, changes labels or the queue,
//! deploys bundles or recovers interrupted files holds an exclusive advisory lock (`flock`) on
//! `<data>/sadp-tui.lock` for as long as it runs. The kernel releases it when the process ends,
//! however it ends (SIGKILL and power cuts included), so a lock is never stale. The file says who
//! holds it (pid, since when, which command) for the one line a second writer is refused with.
//! Readers (and `Store::open` itself) do not take it: SQLite serialises their transactions.

use std::fs::{File, OpenOptions, TryLockError};
use std::io::{Read, Seek, Write};
use std::path::{Path, PathBuf};

use super::StoreError;

/// File name of the writer lock inside the data folder.
pub const LOCK_FILE: &str = "sadp-tui.lock";

/// The data folder's writer lock, held until dropped (or the process ends).
#[derive(Debug)]
pub struct WriterLock {
    _file: File,
    path: PathBuf,
}

impl WriterLock {
    /// Takes the lock of `data_dir` (created if needed) for `command` (`generate`, `the TUI`),
    /// without waiting: another holder is [`StoreError::InUse`], naming its pid and start.
    pub fn acquire(data_dir: &Path, command: &str) -> Result<Self, StoreError> {
        let io = |path: &Path, action, source| StoreError::Io {
            path: path.to_path_buf(),
            action,
            source,
        };
        std::fs::create_dir_all(data_dir)
            .map_err(|e| io(data_dir, "cannot create the data folder", e))?;
        let path = data_dir.join(LOCK_FILE);
        let mut file = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&path)
            .map_err(|e| io(&path, "cannot open the writer lock", e))?;
        match file.try_lock() {
            Ok(()) => {}
            Err(TryLockError::WouldBlock) => {
                let mut text = String::new();
                // What the holder wrote (a few short lines; more is not ours).
                let _ = (&file).take(4096).read_to_string(&mut text);
                return Err(StoreError::InUse {
                    dir: data_dir.to_path_buf(),
                    holder: Holder::parse(&text),
                });
            }
            Err(TryLockError::Error(e)) => return Err(io(&path, "cannot lock", e)),
        }
        let me = format!(
            "pid={}\nsince={}\ncommand={}\n",
            std::process::id(),
            super::now_rfc3339(),
            command.replace(['\n', '\r'], " ")
        );
        file.set_len(0)
            .and_then(|()| file.rewind())
            .and_then(|()| file.write_all(me.as_bytes()))
            .map_err(|e| io(&path, "cannot write the writer lock", e))?;
        Ok(Self { _file: file, path })
    }

    /// The lock file.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

/// Who holds a data folder's lock, as its lock file says.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Holder {
    pub pid: Option<u32>,
    pub since: Option<String>,
    pub command: Option<String>,
}

impl Holder {
    fn parse(text: &str) -> Self {
        let mut holder = Self::default();
        for line in text.lines() {
            let Some((key, value)) = line.split_once('=') else {
                continue;
            };
            let value = value.trim();
            match key.trim() {
                "pid" => holder.pid = value.parse().ok(),
                "since" if !value.is_empty() => holder.since = Some(value.into()),
                "command" if !value.is_empty() => holder.command = Some(value.into()),
                _ => {}
            }
        }
        holder
    }
}

impl Holder {
    /// `: it runs generate` when the holder named its command, else nothing.
    pub fn doing(&self) -> String {
        self.command
            .as_ref()
            .map(|c| format!(": it runs {c}"))
            .unwrap_or_default()
    }
}

impl std::fmt::Display for Holder {
    /// `pid 4242, since 2026-12-20T16:20:00.000Z` (unknown parts say so: the holder may not have
    /// written its name yet).
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.pid {
            Some(pid) => write!(f, "pid {pid}")?,
            None => write!(f, "pid unknown")?,
        }
        write!(f, ", since {}", self.since.as_deref().unwrap_or("unknown"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_second_lock_on_a_folder_is_refused_with_the_holder_until_the_first_is_dropped() {
        let dir = tempfile::tempdir().unwrap();
        let data = dir.path().join("data");
        let first = WriterLock::acquire(&data, "generate").unwrap();
        assert!(first.path().ends_with(LOCK_FILE));
        // flock locks belong to the open file: a second open in this process conflicts too.
        let err = WriterLock::acquire(&data, "the TUI").unwrap_err();
        let line = err.to_string();
        let expected = format!(
            "data folder {} is in use by another sadp-tui (pid {}, since ",
            data.display(),
            std::process::id()
        );
        assert!(line.starts_with(&expected), "{line}");
        assert!(line.contains("): it runs generate; "), "{line}");
        assert!(!line.contains('\n'), "one line: {line}");
        drop(first);
        let again = WriterLock::acquire(&data, "review").unwrap();
        let text = std::fs::read_to_string(again.path()).unwrap();
        assert!(
            text.contains("command=review\n") && !text.contains("generate"),
            "{text}"
        );
    }

    #[test]
    fn a_lock_file_without_a_holder_still_gives_one_line() {
        let holder = Holder::parse("garbage\npid=x\n");
        assert_eq!(holder.to_string(), "pid unknown, since unknown");
        assert_eq!(holder.doing(), "");
        let holder = Holder::parse("pid=7\nsince=2026-12-20T16:00:00.000Z\ncommand=the TUI\n");
        assert_eq!(holder.to_string(), "pid 7, since 2026-12-20T16:00:00.000Z");
        assert_eq!(holder.doing(), ": it runs the TUI");
    }
}
