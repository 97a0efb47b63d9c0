//! Fuzzing the bundle manifest parser (`policy.json`): a real manifest, mutated (bytes, numbers
//! made huge, negative or fractional, keys dropped), must parse or give one error naming
//! `policy.json`, never panic. 256 cases in `make test`; the fuzz run sets
//! `PROPTEST_CASES=1000000` (docs/RELIABILITY.md, "Fuzzing").
#![allow(clippy::unwrap_used)]

use std::path::Path;

use proptest::prelude::*;
use sadp_policy::Manifest;

const SEED: &str = include_str!("../../policies/put_rubbish_in_bin/policy.json");

#[derive(Debug, Clone)]
enum Edit {
    Byte(usize, u8),
    Delete(usize, usize),
    /// Replaces the n-th number with another literal.
    Number(usize, &'static str),
}

fn edit() -> impl Strategy<Value = Edit> {
    let literal = prop_oneof![
        Just("-1"),
        Just("0"),
        Just("1e308"),
        Just("18446744073709551616"),
        Just("4294967295"),
        Just("0.5"),
        Just("null"),
        Just("\"x\""),
        Just("[]"),
        Just("{}"),
    ];
    prop_oneof![
        (any::<usize>(), any::<u8>()).prop_map(|(i, b)| Edit::Byte(i, b)),
        (any::<usize>(), 1usize..64).prop_map(|(i, n)| Edit::Delete(i, n)),
        (any::<usize>(), literal).prop_map(|(i, l)| Edit::Number(i, l)),
    ]
}

fn apply(text: &mut Vec<u8>, e: &Edit) {
    let n = text.len().max(1);
    match *e {
        Edit::Byte(i, b) if !text.is_empty() => text[i % n] = b,
        Edit::Delete(i, len) if !text.is_empty() => {
            let at = i % n;
            let end = (at + len).min(text.len());
            text.drain(at..end);
        }
        Edit::Number(i, lit) => {
            let starts: Vec<usize> = (0..text.len())
                .filter(|&k| {
                    text[k].is_ascii_digit() && (k == 0 || !text[k - 1].is_ascii_alphanumeric())
                })
                .collect();
            if let Some(&at) = starts.get(i % starts.len().max(1)) {
                let end = (at..text.len())
                    .find(|&k| !matches!(text[k], b'0'..=b'9' | b'.' | b'e' | b'E' | b'-' | b'+'))
                    .unwrap_or(text.len());
                text.splice(at..end, lit.bytes());
            }
        }
        _ => {}
    }
}

proptest! {
    #[test]
    fn mutated_manifests_never_panic(edits in proptest::collection::vec(edit(), 1..5)) {
        let mut text = SEED.as_bytes().to_vec();
        for e in &edits {
            apply(&mut text, e);
        }
        let text = String::from_utf8_lossy(&text);
        if let Err(e) = Manifest::parse(&text, Path::new("bundle/policy.json")) {
            let msg = e.to_string();
            prop_assert!(msg.contains("policy.json") && !msg.contains('\n'), "{}", msg);
        }
    }
}

#[test]
fn the_seed_manifest_parses() {
    Manifest::parse(SEED, Path::new("policy.json")).unwrap();
}
