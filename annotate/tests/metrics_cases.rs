//! Metric functions against hand-computed cases (paper §IV-C definitions).

#![allow(clippy::unwrap_used)] // test helpers outside #[test] fns
use sadp_annotate::{
    Confusion, EpisodeScores, MetricsError, SegmentOutcome, Timing, check_teacher_forced, evaluate,
    paper_taus, segment_timing, tau_sweep,
};
use sadp_core::{LabelSet, Segment};

fn labels(ends: &[u32]) -> LabelSet {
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

fn episode(ends: &[u32], scores: &[f32]) -> EpisodeScores {
    let s: Vec<Option<f32>> = scores.iter().copied().map(Some).collect();
    EpisodeScores::new("ep", "task", labels(ends), &s).unwrap()
}

const TAU: f32 = 0.2;

#[test]
fn perfect_prediction() {
    // segments 0..=2, 3..=5: y = 1 1 0 1 1 0
    let ep = episode(&[2, 5], &[0.9, 0.9, 0.1, 0.9, 0.9, 0.1]);
    let m = evaluate(&[ep], TAU).unwrap();
    assert_eq!(
        m.confusion,
        Confusion {
            tp: 2,
            fp: 0,
            fn_: 0,
            tn: 4
        }
    );
    assert_eq!(
        m.timing,
        Timing {
            exact: 2,
            early: 0,
            missed: 0
        }
    );
    assert_eq!(
        (m.balanced_accuracy, m.precision, m.recall, m.f1),
        (1.0, 1.0, 1.0, 1.0)
    );
    assert_eq!((m.exact, m.early, m.missed), (1.0, 0.0, 0.0));
}

#[test]
fn early_missed_and_false_positive_by_hand() {
    // Segment 0 = frames 0..=3 (boundary 3), segment 1 = 4..=6 (boundary 6), segment 2 = 7..=9.
    // scores: seg0 falls below at frame 2 (early, lead 1) and again at 3;
    //         seg1 never below (missed); seg2 below at 9 only (exact).
    let scores = [0.9, 0.8, 0.1, 0.05, 0.9, 0.7, 0.3, 0.9, 0.6, 0.15];
    let ep = episode(&[3, 6, 9], &scores);
    // frames: y=0 at 3, 6, 9. predicted positive (< 0.2): 2, 3, 9.
    // TP = {3, 9} = 2, FN = {6} = 1, FP = {2} = 1, TN = 10 - 4 = 6.
    let m = evaluate(std::slice::from_ref(&ep), TAU).unwrap();
    assert_eq!(
        m.confusion,
        Confusion {
            tp: 2,
            fp: 1,
            fn_: 1,
            tn: 6
        }
    );
    let (p, r, tnr) = (2.0 / 3.0, 2.0 / 3.0, 6.0 / 7.0);
    assert!((m.precision - p).abs() < 1e-12);
    assert!((m.recall - r).abs() < 1e-12);
    assert!((m.balanced_accuracy - (r + tnr) / 2.0).abs() < 1e-12);
    assert!((m.f1 - 2.0 * p * r / (p + r)).abs() < 1e-12);
    assert_eq!(
        m.timing,
        Timing {
            exact: 1,
            early: 1,
            missed: 1
        }
    );
    assert_eq!(
        segment_timing(ep.labels(), ep.scores(), TAU),
        vec![
            SegmentOutcome::Early {
                trigger: 2,
                lead: 1
            },
            SegmentOutcome::Missed,
            SegmentOutcome::Exact { trigger: 9 },
        ]
    );
    // near the threshold (|p - 0.2| <= 0.05): 0.15 only -> 1 of 10 frames
    assert!((m.near_threshold - 0.1).abs() < 1e-12);
}

#[test]
fn trigger_on_the_first_frame_is_early_and_counts_once() {
    // Segment 0..=4: below tau on frames 0 and 4; the trigger is frame 0, so "early" (not exact).
    let ep = episode(&[4], &[0.1, 0.9, 0.9, 0.9, 0.1]);
    let m = evaluate(std::slice::from_ref(&ep), TAU).unwrap();
    assert_eq!(
        m.timing,
        Timing {
            exact: 0,
            early: 1,
            missed: 0
        }
    );
    assert_eq!(
        segment_timing(ep.labels(), ep.scores(), TAU),
        vec![SegmentOutcome::Early {
            trigger: 0,
            lead: 4
        }]
    );
    // the boundary frame is still a per-frame true positive
    assert_eq!(
        m.confusion,
        Confusion {
            tp: 1,
            fp: 1,
            fn_: 0,
            tn: 3
        }
    );
}

#[test]
fn one_frame_segment() {
    // Segments 0..=2, 3..=3 (one frame, its own boundary), 4..=5.
    let ep = episode(&[2, 3, 5], &[0.9, 0.9, 0.1, 0.1, 0.9, 0.9]);
    let outcomes = segment_timing(ep.labels(), ep.scores(), TAU);
    assert_eq!(
        outcomes,
        vec![
            SegmentOutcome::Exact { trigger: 2 },
            SegmentOutcome::Exact { trigger: 3 },
            SegmentOutcome::Missed,
        ]
    );
    // A one-frame segment above tau is missed, never early.
    let ep2 = episode(&[2, 3, 5], &[0.9, 0.9, 0.1, 0.5, 0.9, 0.1]);
    assert_eq!(
        segment_timing(ep2.labels(), ep2.scores(), TAU)[1],
        SegmentOutcome::Missed
    );
}

#[test]
fn only_one_frame_segments_have_no_negatives() {
    let ep = episode(&[0, 1, 2], &[0.1, 0.5, 0.1]);
    let m = evaluate(&[ep], TAU).unwrap();
    assert_eq!(
        m.confusion,
        Confusion {
            tp: 2,
            fp: 0,
            fn_: 1,
            tn: 0
        }
    );
    // BAcc averages the recall of the classes present: only positives here.
    assert!((m.balanced_accuracy - 2.0 / 3.0).abs() < 1e-12);
}

#[test]
fn all_scores_above_tau() {
    let ep = episode(&[2, 5], &[0.9, 0.8, 0.7, 0.9, 0.95, 0.6]);
    let m = evaluate(&[ep], TAU).unwrap();
    assert_eq!(
        m.confusion,
        Confusion {
            tp: 0,
            fp: 0,
            fn_: 2,
            tn: 4
        }
    );
    assert_eq!(
        m.timing,
        Timing {
            exact: 0,
            early: 0,
            missed: 2
        }
    );
    // nothing predicted positive: precision and F1 are 0 (not NaN), BAcc = (0 + 1) / 2
    assert_eq!((m.precision, m.recall, m.f1), (0.0, 0.0, 0.0));
    assert_eq!(m.balanced_accuracy, 0.5);
    assert_eq!(m.missed, 1.0);
    assert!(
        [
            m.balanced_accuracy,
            m.precision,
            m.recall,
            m.f1,
            m.near_threshold
        ]
        .iter()
        .all(|v| v.is_finite())
    );
}

#[test]
fn score_equal_to_tau_is_not_below() {
    let ep = episode(&[1], &[0.9, 0.2]);
    let m = evaluate(&[ep], 0.2).unwrap();
    assert_eq!(m.timing.missed, 1);
}

#[test]
fn episodes_are_pooled() {
    let a = episode(&[1], &[0.9, 0.1]); // exact
    let b = episode(&[2], &[0.9, 0.9, 0.9]); // missed
    let m = evaluate(&[a, b], TAU).unwrap();
    assert_eq!(m.episodes, 2);
    assert_eq!(m.frames, 5);
    assert_eq!(
        m.confusion,
        Confusion {
            tp: 1,
            fp: 0,
            fn_: 1,
            tn: 3
        }
    );
    assert_eq!((m.exact, m.missed), (0.5, 0.5));
}

#[test]
fn sweep_covers_the_paper_range_and_missed_falls_with_tau() {
    let taus = paper_taus();
    assert_eq!(taus.len(), 99);
    assert_eq!((taus[0], taus[19], taus[98]), (0.01, 0.2, 0.99));
    let ep = episode(&[3, 7], &[0.9, 0.8, 0.5, 0.3, 0.95, 0.6, 0.4, 0.15]);
    let sweep = tau_sweep(&[ep], &taus).unwrap();
    // seg0 min is 0.3 at its boundary (exact once tau > 0.3 ... until 0.5 makes frame 2 early)
    let at = |t: f32| &sweep[taus.iter().position(|x| *x == t).unwrap()];
    assert_eq!(
        at(0.2).timing,
        Timing {
            exact: 1,
            early: 0,
            missed: 1
        }
    );
    assert_eq!(
        at(0.31).timing,
        Timing {
            exact: 2,
            early: 0,
            missed: 0
        }
    );
    assert_eq!(
        at(0.51).timing,
        Timing {
            exact: 0,
            early: 2,
            missed: 0
        }
    );
    for w in sweep.windows(2) {
        assert!(w[1].missed <= w[0].missed);
    }
}

#[test]
fn bad_inputs_are_errors_naming_the_frame() {
    let l = labels(&[2]);
    let err = EpisodeScores::new("e7", "t", l.clone(), &[Some(0.5), None, Some(0.1)]).unwrap_err();
    assert!(
        err.to_string()
            .contains("episode e7: frame 1 has no predicted p_t"),
        "{err}"
    );
    let err = EpisodeScores::new("e7", "t", l.clone(), &[Some(0.5)]).unwrap_err();
    assert!(
        err.to_string().contains("1 scores for 3 labelled frames"),
        "{err}"
    );
    let err =
        EpisodeScores::new("e7", "t", l, &[Some(0.5), Some(f32::NAN), Some(0.1)]).unwrap_err();
    assert!(err.to_string().contains("frame 1"), "{err}");
    assert_eq!(evaluate(&[], 0.2).unwrap_err(), MetricsError::NoEpisodes);
    let ep = episode(&[1], &[0.9, 0.1]);
    assert_eq!(
        evaluate(std::slice::from_ref(&ep), 1.5).unwrap_err(),
        MetricsError::Tau(1.5)
    );
    assert!(evaluate(&[ep], f32::NAN).is_err());
}

#[test]
fn teacher_forcing_check_finds_the_first_switched_frame() {
    let l = labels(&[2, 5]);
    assert!(check_teacher_forced("e", &l, &[0, 0, 0, 1, 1, 1]).is_ok());
    let err = check_teacher_forced("e", &l, &[0, 0, 1, 1, 1, 1]).unwrap_err();
    assert!(
        err.to_string()
            .contains("frame 2: recorded p_t is for subgoal 1"),
        "{err}"
    );
}
