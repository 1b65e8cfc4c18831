//! Seed 000's two plots: the learned pick-up time of every trial per design (the seed's Figure 6), and
//! the complexity crossover (log-log). Drawn with plotters and the report's embedded font.

use std::path::Path;

use plotters::prelude::*;

use super::complexity::ComplexityRow;
use super::{Design, ReproError, TrialResult};
use crate::report::{FONT_FAMILY as FAMILY, PlotArea, draw_legend, render_png};

/// A cost read from a complexity row.
type RowCost = fn(&ComplexityRow) -> f64;

const COLOURS: [RGBColor; 4] = [
    RGBColor(214, 39, 40),
    RGBColor(31, 119, 180),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
];

/// The learned pick-up time per trial, one series of points per design.
pub(super) fn pickup_times(
    path: &Path,
    trials: &[TrialResult],
    designs: &[Design],
) -> Result<(), ReproError> {
    let n = trials.iter().map(|t| t.trial + 1).max().unwrap_or(1);
    let top = trials.iter().map(|t| t.pickup_seconds).fold(1.0, f64::max) * 1.1;
    Ok(render_png(path, (1000, 600), |root: &PlotArea<'_>| {
        root.fill(&WHITE)?;
        let mut chart = ChartBuilder::on(root)
            .caption("Seed 000: time of the learned pick-up per trial", (FAMILY, 26))
            .margin(16)
            .margin_right(32)
            .x_label_area_size(52)
            .y_label_area_size(78)
            .build_cartesian_2d(-0.5..(n as f64 - 0.5), 0.0..top)?;
        chart
            .configure_mesh()
            .x_desc("trial")
            .y_desc("pick-up time (s), failed attempts included")
            .x_label_formatter(&|x| format!("{}", x.round() as i64 + 1))
            .axis_desc_style((FAMILY, 18))
            .label_style((FAMILY, 15))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()?;
        for (i, design) in designs.iter().enumerate() {
            let c = COLOURS[i % COLOURS.len()];
            let offset = (i as f64 - (designs.len() as f64 - 1.0) / 2.0) * 0.12;
            let points: Vec<(f64, f64)> = trials
                .iter()
                .filter(|t| t.design == design.name)
                .map(|t| (t.trial as f64 + offset, t.pickup_seconds))
                .collect();
            chart
                .draw_series(points.iter().map(|&p| Circle::new(p, 6, c.filled())))?
                .label(design.name.clone())
                .legend(move |(x, y)| Circle::new((x + 10, y), 6, c.filled()));
        }
        draw_legend(&mut chart, SeriesLabelPosition::LowerRight)
    })?)
}

/// The split's extra cost `solve(N+1) - solve(N)` against the reward costs per estimate, log-log.
pub(super) fn complexity(path: &Path, rows: &[ComplexityRow]) -> Result<(), ReproError> {
    let positive = |v: f64| v.max(1.0);
    let series: [(&str, RowCost); 5] = [
        ("split: solve(N+1) - solve(N)", |r| r.split_cost),
        ("combined reward, 1 visit", |r| r.reward_once),
        ("combined reward, N visits", |r| r.reward_n_visits),
        ("reward + N^2 work", |r| r.reward_quadratic),
        ("reward + N^3 work", |r| r.reward_cubic),
    ];
    let x0 = rows
        .iter()
        .map(|r| r.n as f64)
        .fold(f64::INFINITY, f64::min)
        .min(1e9);
    let x1 = rows.iter().map(|r| r.n as f64).fold(1.0, f64::max);
    let y1 = rows
        .iter()
        .flat_map(|r| series.iter().map(move |(_, f)| positive(f(r))))
        .fold(10.0, f64::max)
        * 2.0;
    Ok(render_png(path, (1000, 600), |root: &PlotArea<'_>| {
        root.fill(&WHITE)?;
        let mut chart = ChartBuilder::on(root)
            .caption("Seed 000: one more state or a costlier reward?", (FAMILY, 26))
            .margin(16)
            .margin_right(32)
            .x_label_area_size(52)
            .y_label_area_size(90)
            .build_cartesian_2d((x0.max(1.0)..x1 * 1.1).log_scale(), (1.0..y1).log_scale())?;
        chart
            .configure_mesh()
            .x_desc("states N")
            .y_desc("nanoseconds per sampling estimate")
            .x_label_formatter(&|x| format!("{x:.0}"))
            .y_label_formatter(&|y| format!("{y:.0}"))
            .axis_desc_style((FAMILY, 18))
            .label_style((FAMILY, 15))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()?;
        for (i, (label, f)) in series.iter().enumerate() {
            let c = if i == 0 {
                BLACK
            } else {
                COLOURS[(i - 1) % COLOURS.len()]
            };
            let width = if i == 0 { 4 } else { 2 };
            chart
                .draw_series(LineSeries::new(
                    rows.iter().map(|r| (r.n as f64, positive(f(r)))),
                    c.stroke_width(width),
                ))?
                .label(*label)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], c.stroke_width(width)));
            chart.draw_series(
                rows.iter()
                    .map(|r| Circle::new((r.n as f64, positive(f(r))), 4, c.filled())),
            )?;
        }
        draw_legend(&mut chart, SeriesLabelPosition::UpperLeft)
    })?)
}
