//! PNG figures (plotters, bitmap backend): the tau sweep (paper Fig. 3) and per-episode score
//! timelines with the active subgoal as bands (Figs. 4–5).

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::font::{FAMILY, ensure_font};
use crate::{ContinuationMetrics, PlotError};

/// One line of the sweep figure: a task (or "all") and its metrics at each tau.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepSeries {
    pub label: String,
    pub points: Vec<ContinuationMetrics>,
}

/// A span of frames `first..=last` with a subgoal text (a label segment or the active subgoal of
/// a rollout).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Band {
    pub text: String,
    pub first: u32,
    pub last: u32,
}

/// What a score timeline shows.
#[derive(Debug, Clone, PartialEq)]
pub struct TimelinePlot {
    pub title: String,
    /// Upper row: the active subgoal over time.
    pub bands: Vec<Band>,
    /// Predicted p_t per frame (`None`: no prediction on that frame).
    pub scores: Vec<Option<f32>>,
    /// Labelled boundary frames (y = 0), drawn as thin vertical lines.
    pub boundaries: Vec<u32>,
    pub tau: f32,
}

/// Reads one metric (0..=1) of a sweep point.
type Metric = fn(&ContinuationMetrics) -> f64;

const COLOURS: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
];

fn colour(i: usize) -> RGBColor {
    COLOURS[i % COLOURS.len()]
}

fn draw_err(path: &Path) -> impl Fn(&dyn std::fmt::Display) -> PlotError + '_ {
    move |e| PlotError::Draw {
        path: path.display().to_string(),
        reason: e.to_string(),
    }
}

macro_rules! tryd {
    ($e:expr, $path:expr) => {
        $e.map_err(|e| draw_err($path)(&e))?
    };
}

/// Writes the tau sweep: F1 (left) and missed-transition rate (right) against tau, one line per
/// series, the default tau as a dashed vertical line.
pub fn plot_tau_sweep(
    path: &Path,
    title: &str,
    series: &[SweepSeries],
    tau: f32,
) -> Result<(), PlotError> {
    ensure_font()?;
    if series.iter().all(|s| s.points.is_empty()) {
        return Err(PlotError::Empty {
            path: path.display().to_string(),
            reason: "no sweep points".into(),
        });
    }
    let root = BitMapBackend::new(path, (1400, 620)).into_drawing_area();
    tryd!(root.fill(&WHITE), path);
    let root = tryd!(
        root.titled(title, (FAMILY, 26).into_font().color(&BLACK)),
        path
    );
    let panels = root.split_evenly((1, 2));
    let metrics: [(&str, Metric); 2] = [
        ("F1 (%)", |m| m.f1),
        ("Missed transitions (%)", |m| m.missed),
    ];
    for (area, (name, get)) in panels.iter().zip(metrics) {
        sweep_panel(area, path, name, series, tau, get)?;
    }
    tryd!(root.present(), path);
    Ok(())
}

fn sweep_panel(
    area: &DrawingArea<BitMapBackend<'_>, Shift>,
    path: &Path,
    name: &str,
    series: &[SweepSeries],
    tau: f32,
    get: Metric,
) -> Result<(), PlotError> {
    let mut chart = tryd!(
        ChartBuilder::on(area)
            .caption(name, (FAMILY, 22))
            .margin(16)
            .x_label_area_size(50)
            .y_label_area_size(64)
            .build_cartesian_2d(0f64..1f64, 0f64..100f64),
        path
    );
    tryd!(
        chart
            .configure_mesh()
            .x_desc("threshold tau")
            .y_desc(name)
            .y_label_formatter(&|y| format!("{y:.0}"))
            .label_style((FAMILY, 16))
            .axis_desc_style((FAMILY, 18))
            .light_line_style(RGBColor(235, 235, 235))
            .draw(),
        path
    );
    for (i, s) in series.iter().enumerate() {
        let c = colour(i);
        let pts = s.points.iter().map(|m| (f64::from(m.tau), 100.0 * get(m)));
        tryd!(
            chart.draw_series(LineSeries::new(pts, c.stroke_width(3))),
            path
        )
        .label(s.label.clone())
        .legend(move |(x, y)| PathElement::new([(x, y), (x + 24, y)], c.stroke_width(3)));
    }
    let t = f64::from(tau);
    tryd!(
        chart.draw_series(DashedLineSeries::new(
            [(t, 0.0), (t, 100.0)],
            8,
            6,
            BLACK.stroke_width(2)
        )),
        path
    )
    .label(format!("tau = {tau:.2} (default)"))
    .legend(|(x, y)| PathElement::new([(x, y), (x + 10, y)], BLACK.stroke_width(2)));
    tryd!(
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .label_font((FAMILY, 16))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw(),
        path
    );
    Ok(())
}

/// Writes one episode's score timeline: the active subgoal as coloured bands on top, p_t with the
/// tau line and the labelled boundaries below, and a key of the subgoal texts.
pub fn plot_score_timeline(path: &Path, plot: &TimelinePlot) -> Result<(), PlotError> {
    ensure_font()?;
    let n = plot.scores.len().max(
        plot.bands
            .iter()
            .map(|b| b.last as usize + 1)
            .max()
            .unwrap_or(0),
    );
    if n == 0 {
        return Err(PlotError::Empty {
            path: path.display().to_string(),
            reason: "no frames".into(),
        });
    }
    let key_rows = plot.bands.len().div_ceil(2) as u32;
    let height = 560 + 26 * key_rows;
    let root = BitMapBackend::new(path, (1400, height)).into_drawing_area();
    tryd!(root.fill(&WHITE), path);
    let root = tryd!(root.titled(&plot.title, (FAMILY, 24).into_font()), path);
    let (top, rest) = root.split_vertically(110);
    let (bottom, key) =
        rest.split_vertically(rest.dim_in_pixel().1.saturating_sub(26 * key_rows + 10));
    let x_max = n as f64;

    let mut bands = tryd!(
        ChartBuilder::on(&top)
            .margin_left(16)
            .margin_right(24)
            .caption("active subgoal", (FAMILY, 18))
            .y_label_area_size(64)
            .build_cartesian_2d(0f64..x_max, 0f64..1f64),
        path
    );
    for (i, b) in plot.bands.iter().enumerate() {
        let (x0, x1) = (f64::from(b.first), f64::from(b.last) + 1.0);
        tryd!(
            bands.draw_series([Rectangle::new(
                [(x0, 0.0), (x1, 1.0)],
                colour(i).mix(0.75).filled()
            )]),
            path
        );
        tryd!(
            bands.draw_series([Text::new(
                format!("{}", i + 1),
                ((x0 + x1) / 2.0, 0.5),
                (FAMILY, 18)
                    .into_font()
                    .color(&BLACK)
                    .pos(Pos::new(HPos::Center, VPos::Center)),
            )]),
            path
        );
    }

    let mut chart = tryd!(
        ChartBuilder::on(&bottom)
            .margin_left(16)
            .margin_right(24)
            .margin_top(8)
            .x_label_area_size(50)
            .y_label_area_size(64)
            // headroom above 1.0 keeps the legend off the curve
            .build_cartesian_2d(0f64..x_max, 0f64..1.4f64),
        path
    );
    tryd!(
        chart
            .configure_mesh()
            .x_desc("frame")
            .y_desc("continuation score p_t")
            .x_label_formatter(&|x| format!("{x:.0}"))
            .y_label_formatter(&|y| if *y > 1.0001 {
                String::new()
            } else {
                format!("{y:.1}")
            })
            .label_style((FAMILY, 16))
            .axis_desc_style((FAMILY, 18))
            .light_line_style(RGBColor(235, 235, 235))
            .draw(),
        path
    );
    let grey = RGBColor(150, 150, 150);
    for (k, &f) in plot.boundaries.iter().enumerate() {
        let x = f64::from(f) + 0.5;
        let drawn = tryd!(
            chart.draw_series(LineSeries::new([(x, 0.0), (x, 1.0)], grey.stroke_width(1))),
            path
        );
        if k == 0 {
            drawn
                .label("labelled boundary (y = 0)")
                .legend(move |(x, y)| {
                    PathElement::new([(x, y), (x + 24, y)], grey.stroke_width(1))
                });
        }
    }
    // p_t, broken where a frame has no prediction.
    let mut runs: Vec<Vec<(f64, f64)>> = vec![Vec::new()];
    for (f, s) in plot.scores.iter().enumerate() {
        match (s, runs.last_mut()) {
            (Some(p), Some(run)) => run.push((f as f64 + 0.5, f64::from(*p))),
            _ => runs.push(Vec::new()),
        }
    }
    let blue = RGBColor(31, 119, 180);
    let mut labelled = false;
    for run in runs.into_iter().filter(|r| !r.is_empty()) {
        let drawn = tryd!(
            chart.draw_series(LineSeries::new(run, blue.stroke_width(2))),
            path
        );
        if !labelled {
            labelled = true;
            drawn.label("predicted p_t").legend(move |(x, y)| {
                PathElement::new([(x, y), (x + 24, y)], blue.stroke_width(2))
            });
        }
    }
    let red = RGBColor(214, 39, 40);
    let t = f64::from(plot.tau);
    tryd!(
        chart.draw_series(DashedLineSeries::new(
            [(0.0, t), (x_max, t)],
            8,
            6,
            red.stroke_width(2)
        )),
        path
    )
    .label(format!("tau = {:.2}", plot.tau))
    .legend(move |(x, y)| PathElement::new([(x, y), (x + 10, y)], red.stroke_width(2)));
    tryd!(
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .label_font((FAMILY, 16))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw(),
        path
    );

    for (i, b) in plot.bands.iter().enumerate() {
        let (col, row) = ((i % 2) as i32, (i / 2) as i32);
        let (x, y) = (80 + col * 660, 4 + row * 26);
        tryd!(
            key.draw(&Rectangle::new(
                [(x, y + 3), (x + 18, y + 19)],
                colour(i).mix(0.75).filled()
            )),
            path
        );
        let text = format!("{}: {} (frames {}–{})", i + 1, b.text, b.first, b.last);
        tryd!(
            key.draw(&Text::new(text, (x + 26, y + 2), (FAMILY, 17))),
            path
        );
    }
    tryd!(root.present(), path);
    Ok(())
}
