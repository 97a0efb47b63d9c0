//! The timeline pane: snapshots in its key states, and the operations the app maps keys to.
#![allow(clippy::unwrap_used)] // test helpers outside #[test] fns

use ratatui::buffer::Buffer;
use ratatui::layout::Rect;
use sadp_core::{LabelSet, Segment};
use sadp_labels::{Edit, Editor};
use sadp_panes::buffer_to_text;
use sadp_panes::timeline::{Review, TimelineState, render};

fn labels() -> LabelSet {
    LabelSet::new(
        120,
        vec![
            Segment::new("grasp the rubbish", 0, 29),
            Segment::new("lift the rubbish", 30, 59),
            Segment::new("move above the bin", 60, 89),
            Segment::new("release into the bin", 90, 119),
        ],
    )
    .unwrap()
}

/// Scores that dip below tau at frames 27 (3 early), 59 (exact), never in segment 2, 119.
fn scores() -> Vec<Option<f32>> {
    (0..120u32)
        .map(|f| {
            Some(match f {
                27 | 59 | 119 => 0.05,
                26 | 58 | 88 => 0.4,
                _ => 0.95,
            })
        })
        .collect()
}

fn state() -> TimelineState {
    TimelineState::new(
        "ep-0003 put_rubbish_in_bin",
        Editor::new(labels(), scores()),
        0.2,
    )
}

fn draw(s: &TimelineState, w: u16, h: u16) -> String {
    let area = Rect::new(0, 0, w, h);
    let mut buf = Buffer::empty(area);
    render(s, area, &mut buf);
    buffer_to_text(&buf)
}

#[test]
fn fitted_view_with_scores_and_cursor() {
    let mut s = state();
    s.seek(45);
    insta::assert_snapshot!("timeline_fit", draw(&s, 65, 12));
}

#[test]
fn zoomed_on_the_selected_boundary() {
    let mut s = state();
    s.next_boundary(); // cursor 29, boundary 1 selected
    s.zoom_in();
    s.zoom_in(); // 2 frames per column
    s.zoom_in(); // 1 frame per column
    assert_eq!(s.zoom, 1);
    insta::assert_snapshot!("timeline_zoomed", draw(&s, 65, 12));
}

#[test]
fn quick_marking_in_progress() {
    let mut s = state();
    s.start_marking(labels().segments().iter().map(|x| x.text.clone()).collect());
    assert!(s.playing);
    for _ in 0..20 {
        s.tick();
    }
    s.mark(); // end of subgoal 1 at frame 20
    insta::assert_snapshot!("timeline_marking", draw(&s, 65, 12));
}

#[test]
fn refused_edit_shows_its_reason_and_labels_stay() {
    let mut s = state();
    s.move_selected(40);
    assert_eq!(s.editor.labels(), &labels());
    assert!(
        s.message
            .contains("boundary 0 can move within frames 0..=58"),
        "{}",
        s.message
    );
    s.reject();
    insta::assert_snapshot!("timeline_refused", draw(&s, 65, 12));
}

#[test]
fn marking_pass_replaces_labels_in_one_undoable_step() {
    let mut s = state();
    s.start_marking(labels().segments().iter().map(|x| x.text.clone()).collect());
    s.faster(); // 2 frames per tick
    for mark_after in [10, 10, 10] {
        for _ in 0..mark_after {
            s.tick();
        }
        s.mark();
    }
    assert!(s.marking.is_none());
    assert!(!s.playing);
    let ends: Vec<u32> = s
        .editor
        .labels()
        .segments()
        .iter()
        .map(|x| x.last)
        .collect();
    assert_eq!(ends, vec![20, 40, 60, 119]);
    assert!(s.editor.is_dirty());
    s.undo();
    assert_eq!(s.editor.labels(), &labels());
}

#[test]
fn navigation_and_snap() {
    let mut s = state();
    s.next_disagreement();
    assert_eq!(s.editor.cursor(), 27); // predicted end before the labelled one
    s.next_boundary();
    assert_eq!((s.editor.cursor(), s.selected), (29, 0));
    s.snap_selected();
    assert_eq!(s.editor.labels().segments()[0].last, 27);
    assert!(
        s.message.contains("snap boundary 0 to frame 27"),
        "{}",
        s.message
    );
    s.select_next();
    s.select_next();
    s.select_next(); // clamps to the last movable boundary
    assert_eq!(s.selected, 2);
    s.edit(Edit::Merge { first: 2 });
    assert_eq!(s.selected, 1);
    s.accept();
    assert_eq!(s.review, Review::Accepted);
    // playback stops at the end
    s.play_pause();
    for _ in 0..200 {
        s.tick();
    }
    assert_eq!((s.editor.cursor(), s.playing), (119, false));
}

#[test]
fn annotate_screen_hosts_the_timeline_under_the_segment_table() {
    use sadp_panes::annotation::{AnnotationState, SegmentRow};
    use sadp_panes::screen::{Screen, ScreenState};
    let segments = labels()
        .segments()
        .iter()
        .map(|s| SegmentRow {
            text: s.text.clone(),
            first: s.first,
            last: s.last,
        })
        .collect();
    let mut timeline = state();
    timeline.seek(45);
    let mut screen = ScreenState {
        screen: Screen::Annotate,
        annotation: AnnotationState {
            episode: "#3 put_rubbish_in_bin".into(),
            n_frames: 120,
            segments,
            cursor: 45,
            revision: "r1".into(),
            review: "unreviewed".into(),
            ..AnnotationState::default()
        },
        timeline: Some(timeline),
        ..ScreenState::default()
    };
    let area = Rect::new(0, 0, 100, 30);
    let mut buf = Buffer::empty(area);
    sadp_panes::screen::render(&screen, area, &mut buf);
    let tall = buffer_to_text(&buf);
    assert!(tall.contains("Timeline"), "{tall}");
    assert!(tall.contains("tau 0.20"), "the p_t strip is drawn: {tall}");
    insta::assert_snapshot!("screen_annotate_with_timeline", tall);

    // A short terminal keeps the segment table only.
    screen.annotation.selected = 1;
    let area = Rect::new(0, 0, 100, 16);
    let mut buf = Buffer::empty(area);
    sadp_panes::screen::render(&screen, area, &mut buf);
    let short = buffer_to_text(&buf);
    assert!(!short.contains("Timeline"), "{short}");
    assert!(short.contains("lift the rubbish"), "{short}");
}
