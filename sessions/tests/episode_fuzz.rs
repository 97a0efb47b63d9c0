//! Fuzzing the episode-file reader: a real episode, mutated (bits flipped, bytes overwritten,
//! lengths forged, cut, spliced), must give `Ok` or one error line, never a panic, a hang or an
//! allocation the file cannot justify. 256 cases in `make test`; the fuzz run sets
//! `PROPTEST_CASES=1000000` (docs/RELIABILITY.md, "Fuzzing").
#![allow(clippy::unwrap_used)]

mod common;

use std::cell::RefCell;
use std::path::PathBuf;

use proptest::prelude::*;
use sadp_sessions::{EpisodeReader, WriterOptions};

thread_local! {
    /// The seed file's bytes and the scratch file each case is written to (in memory when
    /// /dev/shm exists, so a million cases do not wear a disk).
    static SEED: RefCell<Option<(Vec<u8>, PathBuf, tempfile::TempDir)>> = const { RefCell::new(None) };
}

fn with_seed<T>(f: impl FnOnce(&[u8], &std::path::Path) -> T) -> T {
    SEED.with(|cell| {
        let mut cell = cell.borrow_mut();
        let (bytes, path, _dir) = cell.get_or_insert_with(|| {
            let shm = std::path::Path::new("/dev/shm");
            let dir = if shm.is_dir() {
                tempfile::tempdir_in(shm).unwrap()
            } else {
                tempfile::tempdir().unwrap()
            };
            let seed = dir.path().join("seed.mcap");
            let options = WriterOptions {
                chunk_size: 4096,
                ..WriterOptions::default()
            };
            common::write_episode_with(&seed, 9, 24, 16, options);
            let bytes = std::fs::read(&seed).unwrap();
            (bytes, dir.path().join("case.mcap"), dir)
        });
        f(bytes, path)
    })
}

/// One edit of the seed file.
#[derive(Debug, Clone)]
enum Edit {
    FlipBit(usize, u8),
    Overwrite(usize, Vec<u8>),
    /// A forged little-endian u64 (a record length, an offset, a count) at a position.
    Forge(usize, u64),
    Truncate(usize),
    /// Copies `len` bytes from one place over another (a splice of real records).
    Splice(usize, usize, usize),
}

fn edit() -> impl Strategy<Value = Edit> {
    let huge = prop_oneof![
        Just(u64::MAX),
        Just(1u64 << 40),
        Just(u64::from(u32::MAX)),
        0u64..100_000
    ];
    prop_oneof![
        (any::<usize>(), 0u8..8).prop_map(|(i, b)| Edit::FlipBit(i, b)),
        (
            any::<usize>(),
            proptest::collection::vec(any::<u8>(), 1..16)
        )
            .prop_map(|(i, v)| Edit::Overwrite(i, v)),
        (any::<usize>(), huge).prop_map(|(i, v)| Edit::Forge(i, v)),
        any::<usize>().prop_map(Edit::Truncate),
        (any::<usize>(), any::<usize>(), 1usize..4096).prop_map(|(a, b, n)| Edit::Splice(a, b, n)),
    ]
}

fn apply(bytes: &mut Vec<u8>, e: &Edit) {
    let n = bytes.len();
    match *e {
        Edit::FlipBit(i, b) => bytes[i % n] ^= 1 << b,
        Edit::Overwrite(i, ref v) => {
            let at = i % n;
            let end = (at + v.len()).min(n);
            bytes[at..end].copy_from_slice(&v[..end - at]);
        }
        Edit::Forge(i, v) => {
            let at = i % n.saturating_sub(8).max(1);
            let end = (at + 8).min(n);
            bytes[at..end].copy_from_slice(&v.to_le_bytes()[..end - at]);
        }
        Edit::Truncate(i) => bytes.truncate(i % (n + 1)),
        Edit::Splice(from, to, len) => {
            let (from, to) = (from % n, to % n);
            let len = len.min(n - from).min(n - to);
            bytes.copy_within(from..from + len, to);
        }
    }
}

proptest! {
    #[test]
    fn mutated_episode_files_never_panic(edits in proptest::collection::vec(edit(), 1..4)) {
        with_seed(|seed, path| {
            let mut bytes = seed.to_vec();
            for e in &edits {
                if !bytes.is_empty() {
                    apply(&mut bytes, e);
                }
            }
            std::fs::write(path, &bytes).unwrap();
            match EpisodeReader::open_or_recover(path).and_then(|r| r.read().map(|c| (r, c))) {
                Ok((reader, contents)) => {
                    prop_assert_eq!(contents.steps.len() as u64, reader.n_frames());
                    // (A splice can duplicate whole chunks: more steps than written is fine.)
                    prop_assert!(contents.steps.len() <= bytes.len() / 64);
                }
                Err(e) => {
                    let msg = e.to_string();
                    prop_assert!(msg.contains("case.mcap") && !msg.contains('\n'), "{}", msg);
                }
            }
            Ok(())
        })?;
    }
}
