//! Edit operations by hand, and property tests: any edit sequence followed by undo of all
//! restores the original; no sequence produces an invalid label set.
#![allow(clippy::unwrap_used)] // test helpers outside #[test] fns

use proptest::prelude::*;
use sadp_core::{LabelSet, Segment};
use sadp_labels::{Edit, EditError, Editor, QuickMark};

fn set(ends: &[u32]) -> LabelSet {
    let mut first = 0;
    let segs = ends
        .iter()
        .enumerate()
        .map(|(i, &last)| {
            let s = Segment::new(format!("s{i}"), first, last);
            first = last + 1;
            s
        })
        .collect();
    LabelSet::new(first, segs).unwrap()
}

fn ends(l: &LabelSet) -> Vec<u32> {
    l.segments().iter().map(|s| s.last).collect()
}

fn texts(l: &LabelSet) -> Vec<&str> {
    l.segments().iter().map(|s| s.text.as_str()).collect()
}

#[test]
fn move_boundary_by_and_to_cursor() {
    let mut ed = Editor::new(set(&[4, 9, 14]), vec![]);
    ed.move_boundary_by(0, -2).unwrap();
    assert_eq!(ends(ed.labels()), vec![2, 9, 14]);
    assert_eq!(ed.labels().segments()[1].first, 3);
    ed.set_cursor(12);
    ed.move_boundary_to_cursor(1).unwrap();
    assert_eq!(ends(ed.labels()), vec![2, 12, 14]);
    // cannot empty segment 2 (frames 13..=14): moving boundary 1 to 14 is refused
    let before = ed.labels().clone();
    let err = ed.move_boundary_by(1, 2).unwrap_err();
    assert!(
        err.to_string()
            .contains("boundary 1 can move within frames 3..=13"),
        "{err}"
    );
    assert_eq!(ed.labels(), &before);
    // the last segment has no movable boundary
    let err = ed.move_boundary_by(2, -1).unwrap_err();
    assert!(
        err.to_string().contains("boundary 2 does not exist"),
        "{err}"
    );
    assert_eq!(ed.history(), (2, 0));
}

#[test]
fn split_merge_rename_insert_delete() {
    let mut ed = Editor::new(set(&[4, 9]), vec![]);
    ed.set_cursor(6);
    ed.split_at_cursor("lift").unwrap();
    assert_eq!(ends(ed.labels()), vec![4, 6, 9]);
    assert_eq!(texts(ed.labels()), vec!["s0", "s1", "lift"]);
    ed.apply(Edit::Merge { first: 0 }).unwrap();
    assert_eq!(ends(ed.labels()), vec![6, 9]);
    assert_eq!(texts(ed.labels()), vec!["s0", "lift"]);
    ed.apply(Edit::Rename {
        segment: 1,
        text: "release".into(),
    })
    .unwrap();
    ed.apply(Edit::Insert {
        index: 1,
        last: 7,
        text: "approach".into(),
    })
    .unwrap();
    assert_eq!(ends(ed.labels()), vec![6, 7, 9]);
    assert_eq!(texts(ed.labels()), vec!["s0", "approach", "release"]);
    ed.apply(Edit::Delete { index: 2 }).unwrap(); // last: frames go to the previous one
    assert_eq!(ends(ed.labels()), vec![6, 9]);
    assert_eq!(texts(ed.labels()), vec!["s0", "approach"]);
    ed.apply(Edit::Delete { index: 0 }).unwrap(); // frames go to the next one
    assert_eq!(ends(ed.labels()), vec![9]);
    let err = ed.apply(Edit::Delete { index: 0 }).unwrap_err();
    assert!(err.to_string().contains("only segment"), "{err}");
    let err = ed
        .apply(Edit::Rename {
            segment: 0,
            text: "  ".into(),
        })
        .unwrap_err();
    assert!(err.to_string().contains("must not be empty"), "{err}");
    // splitting at the last frame of a segment would leave an empty segment
    ed.set_cursor(9);
    assert!(matches!(
        ed.split_at_cursor("x"),
        Err(EditError::Refused(_))
    ));
    while ed.undo().is_ok() {}
    assert_eq!(ed.labels(), &set(&[4, 9]));
    assert!(!ed.is_dirty());
}

#[test]
fn snap_moves_to_the_first_score_below_tau() {
    let mut scores = vec![Some(0.9); 15];
    scores[7] = Some(0.1); // predicted end of segment 0, labelled at 4
    scores[8] = Some(0.05);
    let mut ed = Editor::new(set(&[4, 14]), scores);
    let why = ed
        .apply(Edit::SnapBoundary {
            boundary: 0,
            tau: 0.2,
        })
        .unwrap();
    assert_eq!(why, "snap boundary 0 to frame 7 (first p_t < 0.20)");
    assert_eq!(ends(ed.labels()), vec![7, 14]);
    // undo puts the boundary back; redo moves it to frame 7 again
    ed.undo().unwrap();
    assert_eq!(ends(ed.labels()), vec![4, 14]);
    ed.redo().unwrap();
    assert_eq!(ends(ed.labels()), vec![7, 14]);
    let err = ed
        .apply(Edit::SnapBoundary {
            boundary: 0,
            tau: 0.01,
        })
        .unwrap_err();
    assert!(
        err.to_string()
            .contains("no predicted p_t below tau 0.01 in frames 0..=13"),
        "{err}"
    );
}

#[test]
fn save_requests_carry_the_reasons_and_clear_when_saved() {
    let mut ed = Editor::new(set(&[4, 9]), vec![]);
    assert!(ed.save_request().is_none());
    ed.move_boundary_by(0, 1).unwrap();
    ed.apply(Edit::Rename {
        segment: 1,
        text: "lift".into(),
    })
    .unwrap();
    let req = ed.save_request().unwrap();
    assert_eq!(
        req.reason,
        "move boundary 0 to frame 5; rename segment 1 to \"lift\""
    );
    ed.mark_saved(&req.labels);
    assert!(!ed.is_dirty());
    ed.undo().unwrap();
    assert_eq!(
        ed.save_request().unwrap().reason,
        "undo rename segment 1 to \"lift\""
    );
    // redo returns to the saved state: clean again
    ed.redo().unwrap();
    assert!(ed.save_request().is_none());
}

#[test]
fn navigation_boundaries_and_disagreements() {
    let mut scores = vec![Some(0.9); 10];
    scores[4] = Some(0.1); // agrees with boundary 4
    scores[6] = Some(0.1); // false positive
    let mut ed = Editor::new(set(&[4, 7, 9]), scores);
    assert_eq!(ed.next_boundary(), Some(4));
    ed.set_cursor(4);
    assert_eq!(ed.next_boundary(), Some(7));
    assert_eq!(ed.previous_boundary(), None);
    assert_eq!(ed.next_disagreement(0.2), Some(6));
    ed.set_cursor(6);
    assert_eq!(ed.next_disagreement(0.2), Some(7)); // boundary 7 not predicted
    ed.set_cursor(100);
    assert_eq!(ed.cursor(), 9);
}

#[test]
fn quick_marking_checks_the_count() {
    let texts = vec!["grasp".to_string(), "lift".into(), "release".into()];
    let mut qm = QuickMark::new(texts, 10).unwrap();
    assert!(qm.labels().unwrap_err().to_string().contains("0 of 2"));
    qm.mark(3).unwrap();
    let err = qm.mark(3).unwrap_err();
    assert!(err.to_string().contains("frames 4..=8"), "{err}");
    assert!(qm.mark(9).is_err()); // the last subgoal needs a frame
    qm.mark(6).unwrap();
    assert!(qm.mark(8).is_err()); // complete
    let labels = qm.clone().labels().unwrap();
    assert_eq!(ends(&labels), vec![3, 6, 9]);
    let mut ed = Editor::new(set(&[4, 5, 9]), vec![]);
    ed.apply(qm.into_edit().unwrap()).unwrap();
    assert_eq!(ed.labels(), &labels);
    ed.undo().unwrap();
    assert_eq!(ed.labels(), &set(&[4, 5, 9]));
}

#[derive(Debug, Clone)]
enum Op {
    Move(usize, i64),
    MoveTo(usize, u32),
    Split(usize, u32, String),
    Merge(usize),
    Rename(usize, String),
    Insert(usize, u32, String),
    Delete(usize),
    Snap(usize, f32),
    Undo,
}

fn op() -> impl Strategy<Value = Op> {
    let text = prop_oneof![Just(" ".to_string()), "[a-z]{1,6}"];
    prop_oneof![
        (0..6usize, -8..8i64).prop_map(|(b, d)| Op::Move(b, d)),
        (0..6usize, 0..50u32).prop_map(|(b, f)| Op::MoveTo(b, f)),
        (0..6usize, 0..50u32, text.clone()).prop_map(|(s, f, t)| Op::Split(s, f, t)),
        (0..6usize).prop_map(Op::Merge),
        (0..6usize, text.clone()).prop_map(|(s, t)| Op::Rename(s, t)),
        (0..6usize, 0..50u32, text).prop_map(|(s, f, t)| Op::Insert(s, f, t)),
        (0..6usize).prop_map(Op::Delete),
        (0..6usize, 0.05..0.9f32).prop_map(|(b, t)| Op::Snap(b, t)),
        Just(Op::Undo),
    ]
}

fn run(ed: &mut Editor, op: &Op) -> Result<String, EditError> {
    match op.clone() {
        Op::Move(b, d) => ed.move_boundary_by(b, d),
        Op::MoveTo(b, to) => ed.apply(Edit::MoveBoundary { boundary: b, to }),
        Op::Split(segment, at, text) => ed.apply(Edit::Split { segment, at, text }),
        Op::Merge(first) => ed.apply(Edit::Merge { first }),
        Op::Rename(segment, text) => ed.apply(Edit::Rename { segment, text }),
        Op::Insert(index, last, text) => ed.apply(Edit::Insert { index, last, text }),
        Op::Delete(index) => ed.apply(Edit::Delete { index }),
        Op::Snap(boundary, tau) => ed.apply(Edit::SnapBoundary { boundary, tau }),
        Op::Undo => ed.undo(),
    }
}

fn assert_valid(l: &LabelSet) {
    let again = LabelSet::new(l.n_frames(), l.segments().to_vec());
    assert_eq!(again.as_ref(), Ok(l));
    let zeros = l.continuation().iter().filter(|y| **y == 0).count();
    assert_eq!(zeros, l.segments().len());
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    #[test]
    fn undo_of_all_restores_and_every_state_is_valid(
        lens in proptest::collection::vec(1u32..10, 1..6),
        scores in proptest::collection::vec(proptest::option::of(0.0..1.0f32), 0..50),
        ops in proptest::collection::vec(op(), 0..40),
    ) {
        let ends: Vec<u32> = lens.iter().scan(0, |acc, l| { *acc += l; Some(*acc - 1) }).collect();
        let original = set(&ends);
        let mut ed = Editor::new(original.clone(), scores);
        for op in &ops {
            let before = ed.labels().clone();
            let history = ed.history();
            match run(&mut ed, op) {
                Ok(_) => {}
                Err(_) => {
                    // a refused edit changes nothing
                    prop_assert_eq!(ed.labels(), &before);
                    prop_assert_eq!(ed.history(), history);
                }
            }
            assert_valid(ed.labels());
        }
        let end = ed.labels().clone();
        let (undoable, _) = ed.history();
        for _ in 0..undoable {
            ed.undo().unwrap();
            assert_valid(ed.labels());
        }
        prop_assert_eq!(ed.labels(), &original);
        prop_assert!(!ed.is_dirty());
        prop_assert!(ed.undo().is_err());
        // and redo of all returns to where the edits ended
        for _ in 0..undoable {
            ed.redo().unwrap();
        }
        prop_assert_eq!(ed.labels(), &end);
    }
}
