//! The perception pane: the camera's clusters (position, size, points) and the plan's target
//! objects with the cluster picked for each. The operator selects a cluster and an object and
//! picks (the keys are the keymap's, on the help line); the rollout takes that cluster's points
//! for the object from then on.
//! Without a camera pipeline (the simulator, `sadp-ursim`'s embedded scene) it says where the
//! target points come from instead.

use ratatui::buffer::Buffer;
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::style::{Color, Modifier, Style};
use ratatui::text::Line;
use ratatui::widgets::{Block, Paragraph, Row, Table, Widget, Wrap};

use crate::text::clip;

/// Where the target points come from, as the pane shows it.
#[derive(Debug, Clone, Default, PartialEq)]
pub enum CameraLine {
    /// Not asked yet (the pane asks when shown).
    #[default]
    Unknown,
    /// No camera pipeline: why, and where the target points come from instead.
    NoCamera(String),
    /// A camera: its serial, image size and the frame time of the listing.
    Camera(String),
    /// The camera pipeline failed on the last capture (stale frame, camera gone): the error.
    Failed(String),
}

/// One cluster of the latest frame.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ClusterRow {
    /// The number a pick names (`#0` has the most points).
    pub index: usize,
    /// Centroid in the robot base frame (m).
    pub centroid: [f32; 3],
    /// Extent along base x, y, z (m).
    pub size: [f32; 3],
    pub points: usize,
}

/// Where a target object stands.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum TargetPick {
    /// Not picked: the rollout pauses until it is.
    #[default]
    Unpicked,
    /// Picked and found in cluster `n` of this listing.
    Cluster(usize),
    /// Picked, but no cluster of this frame lies within the tracking limit: pick it again.
    Lost,
}

/// One object the plan names.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TargetRow {
    pub object: String,
    pub pick: TargetPick,
}

/// What the perception pane shows.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PerceptionState {
    pub camera: CameraLine,
    pub clusters: Vec<ClusterRow>,
    /// The selected cluster (row of `clusters`).
    pub selected: usize,
    /// The plan's target objects (empty before a plan is accepted).
    pub targets: Vec<TargetRow>,
    /// The object the next pick assigns (row of `targets`).
    pub target: usize,
}

impl PerceptionState {
    /// The objects a cluster is picked for, comma separated.
    fn picked_as(&self, index: usize) -> String {
        self.targets
            .iter()
            .filter(|t| t.pick == TargetPick::Cluster(index))
            .map(|t| t.object.as_str())
            .collect::<Vec<_>>()
            .join(", ")
    }
}

/// Draws the perception pane.
pub fn render(state: &PerceptionState, area: Rect, buf: &mut Buffer) {
    let block = Block::bordered().title(" Perception (target clusters) ");
    let inner = block.inner(area);
    block.render(area, buf);
    let w = usize::from(inner.width);
    let (head, style) = match &state.camera {
        CameraLine::Unknown => ("camera: asking the robot worker…".to_owned(), Style::new()),
        CameraLine::NoCamera(why) => (
            format!("no camera pipeline: {why}"),
            Style::new().add_modifier(Modifier::BOLD),
        ),
        CameraLine::Camera(desc) => (format!("camera: {desc}"), Style::new()),
        CameraLine::Failed(e) => (
            format!("camera: NO FRAME — {e}"),
            Style::new().fg(Color::Red).add_modifier(Modifier::BOLD),
        ),
    };
    if let CameraLine::NoCamera(_) = state.camera {
        Paragraph::new(Line::from(head).style(style))
            .wrap(Wrap { trim: true })
            .render(inner, buf);
        return;
    }
    // Camera line, targets line, a blank row, the cluster table.
    let [head_area, targets_area, table_area] = Layout::vertical([
        Constraint::Length(1),
        Constraint::Length(2),
        Constraint::Min(2),
    ])
    .areas(inner);
    Paragraph::new(Line::from(clip(&head, w)).style(style)).render(head_area, buf);
    render_targets(state, targets_area, buf);
    render_clusters(state, table_area, buf);
}

fn render_targets(state: &PerceptionState, area: Rect, buf: &mut Buffer) {
    let w = usize::from(area.width);
    if state.targets.is_empty() {
        let line = "targets: accept a plan to pick its objects (Plan screen: p, then a)";
        Paragraph::new(Line::from(clip(line, w))).render(area, buf);
        return;
    }
    let mut x = area.x;
    let label = "targets: ";
    buf.set_string(x, area.y, label, Style::new());
    x += label.len() as u16;
    for (i, t) in state.targets.iter().enumerate() {
        let pick = match t.pick {
            TargetPick::Unpicked => "unpicked".to_owned(),
            TargetPick::Cluster(n) => format!("#{n}"),
            TargetPick::Lost => "LOST".to_owned(),
        };
        let text = format!("{} = {pick}", t.object);
        let mut style = match t.pick {
            TargetPick::Cluster(_) => Style::new().fg(Color::Green),
            TargetPick::Unpicked | TargetPick::Lost => Style::new().fg(Color::Red),
        };
        let marker = if i == state.target {
            style = style.add_modifier(Modifier::REVERSED);
            "▶"
        } else {
            " "
        };
        let cell = format!("{marker}{text}");
        let room = usize::from(area.right().saturating_sub(x));
        if room == 0 {
            break;
        }
        buf.set_stringn(x, area.y, &cell, room, style);
        x += (cell.chars().count() + 2).min(room) as u16;
    }
}

fn render_clusters(state: &PerceptionState, area: Rect, buf: &mut Buffer) {
    if state.clusters.is_empty() {
        let line = match state.camera {
            CameraLine::Camera(_) => "no clusters in the workspace",
            CameraLine::Failed(_) => "nothing to list without a frame: capture again",
            CameraLine::Unknown | CameraLine::NoCamera(_) => "",
        };
        Paragraph::new(Line::from(line)).render(area, buf);
        return;
    }
    let rows = state.clusters.iter().enumerate().map(|(row, c)| {
        let p = c.centroid;
        let s = c.size.map(|v| v * 100.0);
        let marker = if row == state.selected { ">" } else { " " };
        let picked = state.picked_as(c.index);
        let style = if row == state.selected {
            Style::new().add_modifier(Modifier::BOLD)
        } else {
            Style::new()
        };
        Row::new(vec![
            marker.to_owned(),
            format!("#{}", c.index),
            format!("{:+.3} {:+.3} {:+.3}", p[0], p[1], p[2]),
            format!("{:.0}×{:.0}×{:.0}", s[0], s[1], s[2]),
            c.points.to_string(),
            picked,
        ])
        .style(style)
    });
    let widths = [
        Constraint::Length(1),
        Constraint::Length(4),
        Constraint::Length(21),
        Constraint::Length(10),
        Constraint::Length(6),
        Constraint::Fill(1),
    ];
    let header = Row::new(vec![
        "",
        "#",
        "centroid x y z (m)",
        "size (cm)",
        "points",
        "picked as",
    ])
    .style(Style::new().add_modifier(Modifier::UNDERLINED));
    Widget::render(Table::new(rows, widths).header(header), area, buf);
}
