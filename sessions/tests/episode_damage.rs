//! Damaged episode files: a bit flipped inside a chunk or in a record's length, a file cut at
//! every point, a summary whose counts lie, and files cut off before their first record. Each
//! is one clear error or a recovery that keeps every intact frame, never a panic.
#![allow(clippy::unwrap_used)]

mod common;

use std::path::Path;

use sadp_sessions::{
    EpisodeError, EpisodeReader, EpisodeStatus, Registered, Store, StoreError, WriterOptions,
};

const SEED: u64 = 21;
const STEPS: u32 = 200;
const CHUNK: u64 = 64 * 1024;

/// The chunk records (opcode 0x06) of the data section, as [`records`] gives them.
fn chunk_records(bytes: &[u8]) -> Vec<(usize, u8, usize)> {
    records(bytes).into_iter().filter(|r| r.1 == 0x06).collect()
}

/// Records of the data section: (offset, opcode, body length), up to the data end record.
fn records(bytes: &[u8]) -> Vec<(usize, u8, usize)> {
    let mut out = Vec::new();
    let mut pos = 8;
    while pos + 9 <= bytes.len() {
        let op = bytes[pos];
        let len = u64::from_le_bytes(bytes[pos + 1..pos + 9].try_into().unwrap()) as usize;
        if pos + 9 + len > bytes.len() {
            break;
        }
        out.push((pos, op, len));
        if op == 0x0F {
            break;
        }
        pos += 9 + len;
    }
    out
}

fn episode(dir: &Path) -> Vec<u8> {
    let path = dir.join("source.mcap");
    let options = WriterOptions {
        chunk_size: CHUNK,
        ..WriterOptions::default()
    };
    common::write_episode_with(&path, SEED, STEPS, 512, options);
    std::fs::read(&path).unwrap()
}

/// Checks that every recovered step is the one written under its number, in order; returns the
/// step numbers.
fn kept_steps(reader: &EpisodeReader) -> Vec<u32> {
    let steps = reader.read_steps().unwrap();
    assert_eq!(steps.len() as u64, reader.n_frames());
    let numbers: Vec<u32> = steps.iter().map(|s| s.frame.step).collect();
    assert!(numbers.windows(2).all(|w| w[0] < w[1]), "{numbers:?}");
    for s in &steps {
        let i = s.frame.step;
        assert_eq!(
            s,
            &common::step(SEED, i, 512, i.is_multiple_of(10)),
            "step {i}"
        );
    }
    numbers
}

#[test]
fn a_bit_flipped_chunk_is_skipped_and_the_frames_after_it_are_kept() {
    let dir = tempfile::tempdir().unwrap();
    let bytes = episode(dir.path());
    let chunks = chunk_records(&bytes);
    assert!(chunks.len() >= 10, "{} chunks", chunks.len());
    let (offset, _, len) = chunks[chunks.len() / 2];
    let mut flipped = bytes.clone();
    flipped[offset + 9 + len / 2] ^= 0x10;
    let path = dir.path().join("flipped.mcap");
    std::fs::write(&path, &flipped).unwrap();

    let reader = EpisodeReader::recover(&path).unwrap();
    let report = reader.recovery().unwrap().clone();
    assert_eq!(report.skipped.len(), 1, "{report:?}");
    assert!(
        report.skipped[0].contains(&format!("chunk at byte {offset} damaged")),
        "{report:?}"
    );
    let kept = kept_steps(&reader);
    assert_eq!(
        kept.last(),
        Some(&(STEPS - 1)),
        "the frames after the damage are kept"
    );
    let lost = STEPS as usize - kept.len();
    assert!(lost > 0 && lost <= 30, "{lost} steps lost: {report:?}");
    // The lost steps are one run: the damaged chunk's.
    let first_lost = (0..STEPS).find(|i| !kept.contains(i)).unwrap();
    assert!((first_lost..first_lost + lost as u32).all(|i| !kept.contains(&i)));
}

#[test]
fn a_bit_flipped_length_field_loses_only_its_chunk() {
    let dir = tempfile::tempdir().unwrap();
    let bytes = episode(dir.path());
    let chunks = chunk_records(&bytes);
    let (offset, _, _) = chunks[chunks.len() / 3];
    // The length's top byte (claims petabytes) and its lowest bit (off by one).
    for (byte, bit) in [(offset + 8, 0x40u8), (offset + 1, 0x01)] {
        let mut flipped = bytes.clone();
        flipped[byte] ^= bit;
        let path = dir.path().join(format!("length-{byte}-{bit}.mcap"));
        std::fs::write(&path, &flipped).unwrap();
        let reader = EpisodeReader::recover(&path).unwrap();
        let report = reader.recovery().unwrap().clone();
        assert!(!report.skipped.is_empty(), "{report:?}");
        let kept = kept_steps(&reader);
        assert_eq!(kept.last(), Some(&(STEPS - 1)), "{report:?}");
        assert!(
            kept.len() >= STEPS as usize - 30,
            "{} kept: {report:?}",
            kept.len()
        );
    }
}

#[test]
fn an_episode_cut_anywhere_recovers_a_prefix_of_its_steps() {
    let dir = tempfile::tempdir().unwrap();
    let bytes = episode(dir.path());
    let header_end = {
        let (offset, op, len) = records(&bytes)[0];
        assert_eq!(op, 0x01, "the header comes first");
        offset + 9 + len
    };
    let path = dir.path().join("cut.mcap");
    let mut previous = 0usize;
    let cuts = (0..60).map(|i| bytes.len() * i / 60);
    for cut in [0, 3, 8, header_end].into_iter().chain(cuts) {
        std::fs::write(&path, &bytes[..cut]).unwrap();
        match EpisodeReader::open_or_recover(&path) {
            Err(EpisodeError::Empty { len, .. }) => {
                assert!(cut <= header_end, "cut at {cut} is not empty");
                assert_eq!(len, cut as u64);
            }
            Ok(reader) => {
                let kept = kept_steps(&reader);
                assert_eq!(
                    kept,
                    (0..kept.len() as u32).collect::<Vec<_>>(),
                    "cut at {cut}"
                );
                if cut >= header_end + 1000 {
                    assert!(
                        kept.len() >= previous,
                        "cut at {cut}: fewer steps than before"
                    );
                    previous = kept.len();
                }
            }
            Err(e) => panic!("cut at {cut}: {e}"),
        }
    }
    assert!(previous > 150, "{previous} steps at the last cut");
}

#[test]
fn a_huge_frame_count_in_the_summary_is_an_error_not_an_allocation() {
    let dir = tempfile::tempdir().unwrap();
    let mut bytes = episode(dir.path());
    let n = bytes.len();
    // Footer: opcode, length, summary_start, summary_offset_start, summary_crc; then the magic.
    let summary_start =
        u64::from_le_bytes(bytes[n - 8 - 20..n - 8 - 12].try_into().unwrap()) as usize;
    bytes[n - 12..n - 8].fill(0); // no summary CRC: the forged counts are read as they are
    let mut pos = summary_start;
    let mut forged = 0;
    while pos + 9 <= n - 8 - 29 {
        let op = bytes[pos];
        let len = u64::from_le_bytes(bytes[pos + 1..pos + 9].try_into().unwrap()) as usize;
        if op == 0x0B {
            // Statistics: counts of every channel (u16 id, u64 count) after 46 fixed bytes.
            let body = pos + 9;
            let map_len = u32::from_le_bytes(bytes[body + 42..body + 46].try_into().unwrap());
            let mut e = body + 46;
            while e < body + 46 + map_len as usize {
                bytes[e + 2..e + 10].copy_from_slice(&(1u64 << 62).to_le_bytes());
                e += 10;
                forged += 1;
            }
        }
        pos += 9 + len;
    }
    assert!(forged >= 4, "{forged} channel counts forged");
    let path = dir.path().join("forged.mcap");
    std::fs::write(&path, &bytes).unwrap();

    let reader = EpisodeReader::open(&path).unwrap();
    assert_eq!(reader.n_frames(), 1 << 62);
    let msg = reader.read_steps().unwrap_err().to_string();
    assert!(
        msg.contains("forged.mcap") && msg.contains("200 frames decoded, the index promises"),
        "{msg}"
    );
    let store = Store::open(&dir.path().join("data")).unwrap();
    let msg = store.register_episode(&path).unwrap_err().to_string();
    assert!(msg.contains("do not fit"), "{msg}");
}

#[test]
fn empty_and_header_only_files_are_listed_as_empty_once() {
    let dir = tempfile::tempdir().unwrap();
    let bytes = episode(dir.path());
    let (_, _, header_len) = records(&bytes)[0];
    let store = Store::open(&dir.path().join("data")).unwrap();
    let episodes = store.episodes_dir();
    std::fs::write(episodes.join("a-zero.mcap"), b"").unwrap();
    std::fs::write(episodes.join("b-magic.mcap"), &bytes[..5]).unwrap();
    std::fs::write(episodes.join("c-header.mcap"), &bytes[..8 + 9 + header_len]).unwrap();
    std::fs::write(episodes.join("d-real.mcap"), &bytes).unwrap();

    let err = store
        .register_episode(&episodes.join("a-zero.mcap"))
        .unwrap_err();
    assert!(
        matches!(err, StoreError::Episode(EpisodeError::Empty { len: 0, .. })),
        "{err}"
    );
    assert!(err.to_string().contains("empty (0 bytes"), "{err}");

    let listed = store.register_unlisted().unwrap();
    let outcomes: Vec<_> = listed
        .iter()
        .map(|(p, r)| (p.file_name().unwrap().to_string_lossy().into_owned(), r))
        .collect();
    assert_eq!(outcomes.len(), 4);
    let sizes = [0u64, 5, 8 + 9 + header_len as u64];
    for (i, bytes) in sizes.iter().enumerate() {
        assert_eq!(
            outcomes[i].1.as_ref().unwrap(),
            &Registered::Empty { bytes: *bytes },
            "{}",
            outcomes[i].0
        );
    }
    let Ok(Registered::Episode(real)) = outcomes[3].1 else {
        panic!("{:?}", outcomes[3]);
    };
    assert_eq!(real.status, EpisodeStatus::Recorded);
    assert_eq!(store.empty_episode_files().unwrap().len(), 3);
    // The next start finds nothing new to register, and no error.
    assert!(store.register_unlisted().unwrap().is_empty());
    assert_eq!(store.episodes().unwrap().len(), 1);
}
