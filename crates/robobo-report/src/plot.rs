//! Learning-curve PNGs: one per task (one line per reward function, a band over seeds) and an overview
//! grid (rows tasks, columns reward functions), drawn with plotters and the embedded font.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use image::ImageEncoder;
use plotters::coord::Shift;
use plotters::prelude::*;

use super::error::{ReportError, ReportErrorKind};
use super::font::{FAMILY, ensure_registered};
use super::runs::{CellKey, Metric, RunSeries, group_by_cell, metric_label};
use super::stats::{fraction_above, moving_average, quantile_sorted};
use atomic_files::{create_dir, write as write_atomic};

/// How the learning curves are drawn.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PlotOptions {
    /// The moving-average window in episodes. Default `None`: a tenth of the task's longest run,
    /// rounded, between 1 and 50 episodes.
    pub smoothing_window: Option<usize>,
    /// Width and height in pixels of each task's PNG. Default 1000 x 600.
    pub curve_size: (u32, u32),
    /// Width and height in pixels of one panel of the overview grid. Default 420 x 300.
    pub overview_panel_size: (u32, u32),
}

impl Default for PlotOptions {
    fn default() -> Self {
        PlotOptions {
            smoothing_window: None,
            curve_size: (1000, 600),
            overview_panel_size: (420, 300),
        }
    }
}

/// The height in pixels of the overview's title strip, above its panels.
pub const OVERVIEW_TITLE_HEIGHT: u32 = 60;

/// The PNGs that [`plot_learning_curves`] wrote.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LearningCurvePlots {
    /// One learning-curve PNG per task, by task name: `(task, dir/plots/learning_curve_<task>.png)`.
    pub per_task: Vec<(String, PathBuf)>,
    /// `dir/plots/overview.png`: rows tasks, columns reward functions.
    pub overview: PathBuf,
    /// `dir/plots/performance_profiles.png`: per task, the fraction of runs whose final metric is above
    /// each score, a line per reward function.
    pub performance_profiles: PathBuf,
    /// `dir/plots/q_scale.png`: per task, the median over seeds of max-Q per training episode, a line
    /// per reward function, on a symmetric log axis; `None` when no run measured it.
    pub q_scale: Option<PathBuf>,
}

/// Okabe-Ito colours, distinguishable with the common colour-vision deficiencies; reward functions get
/// them in name order, the same colour on every plot.
const PALETTE: [RGBColor; 7] = [
    RGBColor(0, 114, 178),
    RGBColor(230, 159, 0),
    RGBColor(0, 158, 115),
    RGBColor(213, 94, 0),
    RGBColor(204, 121, 167),
    RGBColor(86, 180, 233),
    RGBColor(120, 120, 120),
];

/// What the band shows, for legends and captions.
pub const BAND_DESCRIPTION: &str = "line: median over seeds; band: 25th-75th percentile over seeds";

/// Draws `dir/plots/learning_curve_<task>.png` for every task and `dir/plots/overview.png`, each written
/// atomically. Each seed's per-episode metric is smoothed by a trailing moving average (the window is in
/// the axis label); per episode the line is the median over seeds and the band spans their 25th to 75th
/// percentile (linear interpolation). Colours follow the reward functions' names, the same on every plot.
///
/// # Errors
/// [`ReportErrorKind::NoRuns`], [`ReportErrorKind::InvalidRun`] or [`ReportErrorKind::DuplicateRun`] for
/// bad input; [`ReportErrorKind::Plot`], [`ReportErrorKind::Encode`] or [`ReportErrorKind::Io`] naming the
/// image.
pub fn plot_learning_curves(
    dir: &Path,
    runs: &[RunSeries],
    options: &PlotOptions,
) -> Result<LearningCurvePlots, ReportError> {
    let cells = group_by_cell(runs)?;
    ensure_registered()?;
    let plots_dir = dir.join("plots");
    create_dir(&plots_dir)?;

    let tasks = task_curves(&cells, options.smoothing_window);
    let rewards: Vec<&str> = {
        let mut names: Vec<&str> = cells.keys().map(|(_, reward)| reward.as_str()).collect();
        names.sort_unstable();
        names.dedup();
        names
    };
    let colour = |reward: &str| {
        let i = rewards.iter().position(|r| *r == reward).unwrap_or(0);
        PALETTE[i % PALETTE.len()]
    };

    let mut per_task = Vec::with_capacity(tasks.len());
    for task in &tasks {
        let path = plots_dir.join(format!("learning_curve_{}.png", task.name));
        render_png(&path, options.curve_size, |root| draw_task(root, task, &colour))?;
        per_task.push((task.name.clone(), path));
    }

    let (panel_w, panel_h) = options.overview_panel_size;
    let cols = rewards.len().max(1) as u32;
    let size = (
        panel_w * cols,
        panel_h * tasks.len().max(1) as u32 + OVERVIEW_TITLE_HEIGHT,
    );
    let overview = plots_dir.join("overview.png");
    render_png(&overview, size, |root| {
        draw_overview(root, &tasks, &rewards, &colour)
    })?;

    let performance_profiles = plots_dir.join("performance_profiles.png");
    let size = (
        (panel_w * 3 / 2) * tasks.len().max(1) as u32,
        panel_h * 3 / 2 + OVERVIEW_TITLE_HEIGHT,
    );
    render_png(&performance_profiles, size, |root| {
        draw_profiles(root, &cells, &tasks, &colour)
    })?;
    let scales = super::qscale::cell_q_scales(runs);
    let q_scale = if scales.is_empty() {
        None
    } else {
        let path = plots_dir.join("q_scale.png");
        let task_names: Vec<&str> = tasks.iter().map(|t| t.name.as_str()).collect();
        // Wide enough for the title strip's description even with one task.
        let size = (
            ((panel_w * 3 / 2) * tasks.len().max(1) as u32).max(1000),
            panel_h * 3 / 2 + OVERVIEW_TITLE_HEIGHT,
        );
        render_png(&path, size, |root| {
            draw_q_scale(root, &scales, &task_names, &colour)
        })?;
        Some(path)
    };
    Ok(LearningCurvePlots {
        per_task,
        overview,
        performance_profiles,
        q_scale,
    })
}

/// The symmetric log transform of the Q-scale plot's y axis (matplotlib's `symlog`, threshold 1):
/// linear within [-1, 1], then one unit per decade: 1 -> 1, 10 -> 2, 100 -> 3, -10 -> -2.
fn symlog(y: f64) -> f64 {
    if y.abs() <= 1.0 {
        y
    } else {
        y.signum() * (1.0 + y.abs().log10())
    }
}

/// The inverse of [`symlog`], for the tick labels.
fn symlog_inverse(t: f64) -> f64 {
    if t.abs() <= 1.0 {
        t
    } else {
        t.signum() * 10f64.powf(t.abs() - 1.0)
    }
}

/// A symlog tick's label: the value it stands for, rounded for reading (0, 0.5, 1, 3.2, 10, 32, 100, ...).
fn symlog_tick(t: &f64) -> String {
    let v = symlog_inverse(*t);
    if v.abs() >= 10.0 {
        format!("{v:.0}")
    } else if v.abs() >= 1.0 || v == 0.0 {
        let s = format!("{v:.1}");
        s.strip_suffix(".0").map(str::to_string).unwrap_or(s)
    } else {
        format!("{v:.2}")
    }
}

/// What the Q-scale plot shows, for its title strip and the report.
pub(crate) const Q_SCALE_PLOT_DESCRIPTION: &str = "median over seeds of the mean max-Q over each run's probe set, \
     after every training episode (symmetric log axis: linear within [-1, 1], then per decade)";

/// Per task a panel: for each reward function whose runs measured it, the median over seeds of max-Q per
/// training episode, on a symlog axis.
fn draw_q_scale(
    root: &Area<'_>,
    scales: &[super::qscale::CellQScale],
    tasks: &[&str],
    colour: &dyn Fn(&str) -> RGBColor,
) -> DrawResult {
    let body = title_strip(
        root,
        "Q-value scale per training episode",
        Q_SCALE_PLOT_DESCRIPTION,
    )?;
    let panels = body.split_evenly((1, tasks.len().max(1)));
    for (task, panel) in tasks.iter().zip(&panels) {
        let cells: Vec<&super::qscale::CellQScale> = scales.iter().filter(|c| c.task == *task).collect();
        let points = cells.iter().flat_map(|c| c.per_episode.iter());
        let (mut low, mut high, mut episodes) = (0.0f64, 1.0f64, 2usize);
        for &(e, q) in points {
            (low, high, episodes) = (low.min(symlog(q)), high.max(symlog(q)), episodes.max(e));
        }
        let pad = (high - low) * 0.05;
        let mut chart = ChartBuilder::on(panel)
            .caption(*task, (FAMILY, 18))
            .margin(10)
            .margin_right(24)
            .x_label_area_size(44)
            .y_label_area_size(64)
            .build_cartesian_2d(1.0..episodes as f64, (low - pad)..(high + pad))?;
        chart
            .configure_mesh()
            .x_desc("training episode")
            .x_label_formatter(&episode_tick)
            .x_labels(episode_labels(episodes, 6))
            .y_desc("max-Q (median over seeds)")
            .y_label_formatter(&symlog_tick)
            .axis_desc_style((FAMILY, 14))
            .label_style((FAMILY, 13))
            .y_labels(8)
            .light_line_style(RGBColor(238, 238, 238))
            .draw()?;
        for cell in cells {
            let c = colour(&cell.reward);
            chart
                .draw_series(LineSeries::new(
                    cell.per_episode.iter().map(|&(e, q)| (e as f64, symlog(q))),
                    c.stroke_width(3),
                ))?
                .label(format!("{} ({})", cell.reward, seeds_label(cell.seeds)))
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], c.stroke_width(3)));
        }
        draw_legend(&mut chart, SeriesLabelPosition::UpperLeft)?;
    }
    Ok(())
}

/// What a performance profile shows, for its title and the report.
pub const PROFILE_DESCRIPTION: &str = "performance profile: the fraction of runs (seeds) whose final \
     greedy metric is above each score (Agarwal et al. 2021); a curve above another is better everywhere";

/// Per task a panel: for each reward function, the fraction of its runs' final metrics above each score
/// on the task's range (sampled at 200 points, so the steps show).
fn draw_profiles(
    root: &Area<'_>,
    cells: &BTreeMap<CellKey, Vec<&RunSeries>>,
    tasks: &[TaskCurves],
    colour: &dyn Fn(&str) -> RGBColor,
) -> DrawResult {
    let body = title_strip(
        root,
        "Performance profiles of the final greedy metric",
        PROFILE_DESCRIPTION,
    )?;
    let panels = body.split_evenly((1, tasks.len().max(1)));
    for (task, panel) in tasks.iter().zip(&panels) {
        let finals: Vec<(&str, Vec<f64>)> = (cells.iter())
            .filter(|((t, _), _)| *t == task.name)
            .map(|((_, reward), runs)| (reward.as_str(), runs.iter().map(|r| r.final_metric).collect()))
            .collect();
        let all = finals.iter().flat_map(|(_, v)| v.iter().copied());
        let (low, high) = all.fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), x| {
            (l.min(x), h.max(x))
        });
        let (low, high) = if high - low > 1e-9 {
            (low, high)
        } else {
            (low - 0.5, low + 0.5)
        };
        let pad = (high - low) * 0.03;
        let (x0, x1) = (low - pad, high + pad);
        let (label, unit) = metric_label(&task.metric);
        let mut chart = ChartBuilder::on(panel)
            .caption(task.name.as_str(), (FAMILY, 18))
            .margin(10)
            .margin_right(24)
            .x_label_area_size(44)
            .y_label_area_size(56)
            .build_cartesian_2d(x0..x1, 0.0..1.05)?;
        chart
            .configure_mesh()
            .x_desc(unit.map_or_else(|| label.clone(), |u| format!("{label} ({u})")))
            .y_desc("fraction of runs above")
            .axis_desc_style((FAMILY, 14))
            .label_style((FAMILY, 13))
            .x_labels(6)
            .y_labels(6)
            .light_line_style(RGBColor(238, 238, 238))
            .draw()?;
        for (reward, scores) in &finals {
            let c = colour(reward);
            let points = (0..=200).map(|i| {
                let tau = x0 + (x1 - x0) * f64::from(i) / 200.0;
                (tau, fraction_above(scores, tau).unwrap_or(0.0))
            });
            chart
                .draw_series(LineSeries::new(points, c.stroke_width(3)))?
                .label(format!("{reward} ({})", seeds_label(scores.len())))
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], c.stroke_width(3)));
        }
        draw_legend(&mut chart, SeriesLabelPosition::UpperRight)?;
    }
    Ok(())
}

/// One task's smoothed curves.
struct TaskCurves {
    name: String,
    metric: Metric,
    window: usize,
    episodes: usize,
    /// Every per-episode value is 0 or 1 (a success flag): its moving average is a success rate.
    binary: bool,
    /// The band's lowest and highest values over all its reward functions.
    y_range: (f64, f64),
    curves: Vec<Curve>,
}

/// One cell's curve: per episode `(episode, q25, median, q75)` over seeds.
struct Curve {
    reward: String,
    n_seeds: usize,
    points: Vec<(f64, f64, f64, f64)>,
}

fn task_curves(cells: &BTreeMap<CellKey, Vec<&RunSeries>>, window: Option<usize>) -> Vec<TaskCurves> {
    let mut tasks: Vec<TaskCurves> = Vec::new();
    for ((task, _), runs) in cells {
        if tasks.last().is_none_or(|t| &t.name != task) {
            let episodes = cells
                .iter()
                .filter(|((t, _), _)| t == task)
                .flat_map(|(_, runs)| runs.iter().map(|r| r.per_episode.len()))
                .max()
                .unwrap_or(0);
            let auto = ((episodes as f64 / 10.0).round() as usize).clamp(1, 50);
            tasks.push(TaskCurves {
                name: task.clone(),
                metric: runs[0].metric.clone(),
                window: window.unwrap_or(auto).max(1),
                episodes,
                binary: true,
                y_range: (f64::INFINITY, f64::NEG_INFINITY),
                curves: Vec::new(),
            });
        }
        let Some(current) = tasks.last_mut() else { continue };
        current.binary &= runs
            .iter()
            .flat_map(|r| &r.per_episode)
            .all(|&x| x == 0.0 || x == 1.0);
        let curve = cell_curve(runs, current.window);
        for &(_, low, _, high) in &curve.points {
            current.y_range = (current.y_range.0.min(low), current.y_range.1.max(high));
        }
        current.curves.push(curve);
    }
    tasks
}

fn cell_curve(runs: &[&RunSeries], window: usize) -> Curve {
    let smoothed: Vec<Vec<f64>> = runs
        .iter()
        .map(|r| moving_average(&r.per_episode, window))
        .collect();
    let episodes = smoothed.iter().map(Vec::len).max().unwrap_or(0);
    let mut column = Vec::with_capacity(smoothed.len());
    let points = (0..episodes)
        .filter_map(|i| {
            column.clear();
            column.extend(smoothed.iter().filter_map(|s| s.get(i).copied()));
            column.sort_by(f64::total_cmp);
            let q = |p| quantile_sorted(&column, p);
            Some(((i + 1) as f64, q(0.25)?, q(0.5)?, q(0.75)?))
        })
        .collect();
    Curve {
        reward: runs[0].reward.clone(),
        n_seeds: runs.len(),
        points,
    }
}

/// The y axis: from `min(0, lowest)` to a little above the highest value; never an empty range.
fn y_axis(range: (f64, f64)) -> (f64, f64) {
    let (low, high) = if range.0.is_finite() { range } else { (0.0, 1.0) };
    let low = low.min(0.0);
    let span = if high - low > 1e-9 { high - low } else { 1.0 };
    (low, low + span * 1.12)
}

fn x_axis(episodes: usize) -> (f64, f64) {
    (1.0, (episodes.max(2)) as f64)
}

fn y_description(task: &TaskCurves) -> String {
    format!(
        "{}, moving average of {} episodes",
        short_y_description(task),
        task.window
    )
}

/// The metric with its unit, or "success rate" for a 0/1 metric.
fn short_y_description(task: &TaskCurves) -> String {
    let (label, unit) = metric_label(&task.metric);
    match unit {
        _ if task.binary => format!("{label} (success rate)"),
        Some(unit) => format!("{label} ({unit})"),
        None => label,
    }
}

/// "1 seed", "3 seeds".
fn seeds_label(n: usize) -> String {
    if n == 1 {
        "1 seed".to_string()
    } else {
        format!("{n} seeds")
    }
}

/// How many x labels to ask plotters for: at most `wanted`, and no more than the episodes, so that a short
/// run's ticks fall on whole episodes (asked for 10 labels over 3 episodes, plotters places them every
/// 0.2, which whole-number labels print as 1, 1, 2, 2, 2, 3).
fn episode_labels(episodes: usize, wanted: usize) -> usize {
    wanted.min(episodes.max(2))
}

/// Episode ticks are whole numbers.
fn episode_tick(x: &f64) -> String {
    format!("{x:.0}")
}

/// The drawing area a plot is drawn on.
pub type Area<'a> = DrawingArea<BitMapBackend<'a>, Shift>;
/// What drawing a plot returns: plotters' errors are boxed, as its own examples do.
pub type DrawResult = Result<(), Box<dyn std::error::Error>>;

fn draw_task(root: &Area<'_>, task: &TaskCurves, colour: &dyn Fn(&str) -> RGBColor) -> DrawResult {
    root.fill(&WHITE)?;
    let (label, _) = metric_label(&task.metric);
    let (x0, x1) = x_axis(task.episodes);
    let (y0, y1) = y_axis(task.y_range);
    let mut chart = ChartBuilder::on(root)
        .caption(
            format!("{}: {label} per training episode", task.name),
            (FAMILY, 26),
        )
        .margin(16)
        .margin_right(32)
        .x_label_area_size(52)
        .y_label_area_size(78)
        .build_cartesian_2d(x0..x1, y0..y1)?;
    chart
        .configure_mesh()
        .x_desc("training episode")
        .x_label_formatter(&episode_tick)
        .x_labels(episode_labels(task.episodes, 10))
        .y_desc(y_description(task))
        .axis_desc_style((FAMILY, 18))
        .label_style((FAMILY, 15))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()?;
    for curve in &task.curves {
        draw_band(&mut chart, curve, colour(&curve.reward))?;
    }
    for curve in &task.curves {
        let c = colour(&curve.reward);
        chart
            .draw_series(LineSeries::new(
                curve.points.iter().map(|p| (p.0, p.2)),
                c.stroke_width(3),
            ))?
            .label(format!("{} ({})", curve.reward, seeds_label(curve.n_seeds)))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], c.stroke_width(3)));
    }
    chart
        .draw_series(std::iter::empty::<Polygon<(f64, f64)>>())?
        .label(BAND_DESCRIPTION)
        .legend(|(x, y)| Rectangle::new([(x, y - 6), (x + 24, y + 6)], BLACK.mix(0.2).filled()));
    draw_legend(&mut chart, SeriesLabelPosition::UpperLeft)
}

/// Draws `chart`'s series labels at `position` in the one legend style of every plot: a translucent
/// white box with a grey border, the embedded font at 16 px.
pub fn draw_legend<'a, 'b: 'a, CT: CoordTranslate>(
    chart: &mut ChartContext<'a, BitMapBackend<'b>, CT>,
    position: SeriesLabelPosition,
) -> DrawResult {
    chart
        .configure_series_labels()
        .position(position)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.5))
        .label_font((FAMILY, 16))
        .draw()?;
    Ok(())
}

fn draw_band<'a>(
    chart: &mut ChartContext<
        'a,
        BitMapBackend<'a>,
        Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
    >,
    curve: &Curve,
    c: RGBColor,
) -> DrawResult {
    let outline: Vec<(f64, f64)> = curve
        .points
        .iter()
        .map(|p| (p.0, p.3))
        .chain(curve.points.iter().rev().map(|p| (p.0, p.1)))
        .collect();
    chart.draw_series(std::iter::once(Polygon::new(outline, c.mix(0.22).filled())))?;
    Ok(())
}

/// Fills `root` white and writes a figure's title and its description in the strip at its top; returns the
/// area below the strip.
fn title_strip<'a>(
    root: &Area<'a>,
    title: &str,
    description: &str,
) -> Result<Area<'a>, Box<dyn std::error::Error>> {
    root.fill(&WHITE)?;
    let (header, body) = root.split_vertically(OVERVIEW_TITLE_HEIGHT);
    header.draw_text(title, &(FAMILY, 24).into_font().color(&BLACK), (16, 8))?;
    header.draw_text(
        description,
        &(FAMILY, 15).into_font().color(&BLACK.mix(0.75)),
        (16, 38),
    )?;
    Ok(body)
}

fn draw_overview(
    root: &Area<'_>,
    tasks: &[TaskCurves],
    rewards: &[&str],
    colour: &dyn Fn(&str) -> RGBColor,
) -> DrawResult {
    let body = title_strip(
        root,
        "Learning curves: rows are tasks, columns reward functions",
        &format!("{BAND_DESCRIPTION}; each seed smoothed by a moving average (window in the panel title)"),
    )?;
    let panels = body.split_evenly((tasks.len().max(1), rewards.len().max(1)));
    for (row, task) in tasks.iter().enumerate() {
        let (x0, x1) = x_axis(task.episodes);
        let (y0, y1) = y_axis(task.y_range);
        let y_desc = short_y_description(task);
        for (col, reward) in rewards.iter().enumerate() {
            let Some(panel) = panels.get(row * rewards.len() + col) else {
                continue;
            };
            let curve = task.curves.iter().find(|c| c.reward == *reward);
            let seeds = curve.map_or(0, |c| c.n_seeds);
            let mut chart = ChartBuilder::on(panel)
                .caption(
                    format!(
                        "{} / {reward} ({}, window {})",
                        task.name,
                        seeds_label(seeds),
                        task.window
                    ),
                    (FAMILY, 15),
                )
                .margin(8)
                .margin_right(20)
                .x_label_area_size(34)
                .y_label_area_size(48)
                .build_cartesian_2d(x0..x1, y0..y1)?;
            chart
                .configure_mesh()
                .x_desc("episode")
                .x_label_formatter(&episode_tick)
                .y_desc(y_desc.as_str())
                .axis_desc_style((FAMILY, 13))
                .label_style((FAMILY, 12))
                .x_labels(episode_labels(task.episodes, 5))
                .y_labels(5)
                .light_line_style(RGBColor(238, 238, 238))
                .draw()?;
            match curve {
                Some(curve) => {
                    let c = colour(reward);
                    draw_band(&mut chart, curve, c)?;
                    chart.draw_series(LineSeries::new(
                        curve.points.iter().map(|p| (p.0, p.2)),
                        c.stroke_width(2),
                    ))?;
                }
                None => {
                    let (w, h) = panel.dim_in_pixel();
                    panel.draw_text(
                        "not run",
                        &(FAMILY, 16).into_font().color(&BLACK.mix(0.6)),
                        (w as i32 / 2 - 28, h as i32 / 2),
                    )?;
                }
            }
        }
    }
    Ok(())
}

/// Renders `draw` into an RGB buffer of `width x height` (with the embedded font registered), encodes it
/// as PNG and writes it atomically to `path`: every plot of the crate is written this way.
pub fn render_png(
    path: &Path,
    (width, height): (u32, u32),
    draw: impl FnOnce(&Area<'_>) -> DrawResult,
) -> Result<(), ReportError> {
    ensure_registered()?;
    let mut pixels = vec![0u8; width as usize * height as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut pixels, (width, height)).into_drawing_area();
        let plot_error = |e: &dyn std::fmt::Display| {
            ReportError::from(ReportErrorKind::Plot {
                path: path.to_path_buf(),
                message: e.to_string(),
            })
        };
        draw(&root).map_err(|e| plot_error(&e))?;
        root.present().map_err(|e| plot_error(&e))?;
    }
    let mut png = Vec::new();
    image::codecs::png::PngEncoder::new(&mut png)
        .write_image(&pixels, width, height, image::ExtendedColorType::Rgb8)
        .map_err(|e| ReportErrorKind::Encode {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
    Ok(write_atomic(path, &png)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn series(task: &str, reward: &str, seed: u64, per_episode: Vec<f64>) -> RunSeries {
        RunSeries {
            task: task.into(),
            reward: reward.into(),
            seed,
            metric: Metric::new("distance_without_collision", "m"),
            secondary: Default::default(),
            time: None,
            max_q: Vec::new(),
            final_metric: per_episode.last().copied().unwrap_or(0.0),
            per_episode,
        }
    }

    #[test]
    fn a_cell_curve_is_the_median_and_quartiles_of_the_smoothed_seeds() {
        let a = series("avoid", "r", 0, vec![0.0, 2.0, 4.0]);
        let b = series("avoid", "r", 1, vec![2.0, 4.0, 6.0]);
        let c = series("avoid", "r", 2, vec![4.0, 6.0]);
        // Window 2: a -> [0, 1, 3], b -> [2, 3, 5], c -> [4, 5].
        let curve = cell_curve(&[&a, &b, &c], 2);
        assert_eq!(curve.n_seeds, 3);
        // Episode 1: [0, 2, 4] -> q25 1, median 2, q75 3. Episode 3: only a and b, [3, 5] -> 3.5, 4, 4.5.
        assert_eq!(
            curve.points,
            vec![(1.0, 1.0, 2.0, 3.0), (2.0, 2.0, 3.0, 4.0), (3.0, 3.5, 4.0, 4.5)]
        );
    }

    #[test]
    fn the_automatic_window_is_a_tenth_of_the_longest_run() {
        let runs = vec![
            series("avoid", "r", 0, vec![1.0; 200]),
            series("avoid", "s", 0, vec![1.0; 30]),
        ];
        let cells = group_by_cell(&runs).unwrap();
        assert_eq!(task_curves(&cells, None)[0].window, 20);
        assert_eq!(task_curves(&cells, Some(7))[0].window, 7);
        let short = vec![series("avoid", "r", 0, vec![1.0; 3])];
        assert_eq!(task_curves(&group_by_cell(&short).unwrap(), None)[0].window, 1);
    }

    #[test]
    fn each_reward_gets_its_line_and_a_visible_band() {
        let dir = std::env::temp_dir().join(format!("robobo-plot-pixels-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let mut runs = Vec::new();
        for (i, reward) in ["a", "b"].iter().enumerate() {
            for seed in 0..4 {
                // Seeds spread by 2 m: a band 2 m wide (25th-75th percentile) around each rising line.
                let offset = 4.0 * i as f64 + seed as f64 * 1.0;
                runs.push(series(
                    "avoid",
                    reward,
                    seed,
                    (0..30).map(|e| offset + e as f64 * 0.1).collect(),
                ));
            }
        }
        let plots = plot_learning_curves(&dir, &runs, &PlotOptions::default()).unwrap();
        let image = image::open(&plots.per_task[0].1).unwrap().to_rgb8();
        let count = |rgb: [u8; 3], tolerance: i16| {
            image
                .pixels()
                .filter(|p| {
                    p.0.iter()
                        .zip(rgb)
                        .all(|(&a, b)| (i16::from(a) - i16::from(b)).abs() <= tolerance)
                })
                .count()
        };
        for colour in &PALETTE[..2] {
            let line = [colour.0, colour.1, colour.2];
            // The band: the colour at 22% over white.
            let tint = line.map(|c| (255.0 - 0.22 * (255.0 - f64::from(c))).round() as u8);
            assert!(count(line, 0) > 500, "line {line:?}: {} pixels", count(line, 0));
            assert!(count(tint, 2) > 5_000, "band {tint:?}: {} pixels", count(tint, 2));
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn axes_are_never_empty() {
        assert_eq!(y_axis((2.0, 2.0)), (0.0, 2.0 * 1.12));
        assert_eq!(y_axis((0.0, 0.0)), (0.0, 1.12));
        assert_eq!(y_axis((-1.0, 1.0)), (-1.0, -1.0 + 2.0 * 1.12));
        assert_eq!(x_axis(1), (1.0, 2.0));
        assert_eq!(x_axis(50), (1.0, 50.0));
    }

    /// The x labels plotters draws for a run of `episodes`, asked for `wanted`, through the plots' own
    /// axis, label count and formatter.
    fn drawn_episode_labels(episodes: usize, wanted: usize) -> Vec<String> {
        ensure_registered().unwrap();
        let labels = std::cell::RefCell::new(Vec::new());
        let mut pixels = vec![0u8; 400 * 300 * 3];
        {
            let root = BitMapBackend::with_buffer(&mut pixels, (400, 300)).into_drawing_area();
            let (x0, x1) = x_axis(episodes);
            let mut chart = ChartBuilder::on(&root)
                .x_label_area_size(30)
                .y_label_area_size(30)
                .build_cartesian_2d(x0..x1, 0.0..1.0)
                .unwrap();
            let record = |x: &f64| {
                let label = episode_tick(x);
                labels.borrow_mut().push(label.clone());
                label
            };
            chart
                .configure_mesh()
                .x_labels(episode_labels(episodes, wanted))
                .x_label_formatter(&record)
                .label_style((FAMILY, 12))
                .draw()
                .unwrap();
        }
        labels.into_inner()
    }

    #[test]
    fn episode_ticks_are_distinct_whole_numbers() {
        for episodes in [2, 3, 5, 7, 40, 200] {
            for wanted in [5, 10] {
                let labels = drawn_episode_labels(episodes, wanted);
                let mut distinct = labels.clone();
                distinct.dedup();
                assert_eq!(distinct, labels, "{episodes} episodes, {wanted} labels asked for");
                assert!(labels.len() >= 2, "{episodes} episodes: {labels:?}");
            }
        }
        // A 3-episode run labels every episode once (before: 1, 1, 2, 2, 2, 3).
        assert_eq!(drawn_episode_labels(3, 10), ["1", "2", "3"]);
    }

    #[test]
    fn symlog_is_linear_near_zero_and_a_unit_per_decade_beyond() {
        for (y, t) in [
            (0.0, 0.0),
            (0.5, 0.5),
            (1.0, 1.0),
            (10.0, 2.0),
            (100.0, 3.0),
            (-1000.0, -4.0),
        ] {
            assert!((symlog(y) - t).abs() < 1e-12, "symlog({y}) = {}", symlog(y));
            assert!((symlog_inverse(t) - y).abs() < 1e-9 * y.abs().max(1.0));
        }
        let labels: Vec<String> = [0.0, 0.5, 1.0, 1.5, 2.0, 3.5, -2.0]
            .iter()
            .map(symlog_tick)
            .collect();
        assert_eq!(labels, ["0", "0.50", "1", "3.2", "10", "316", "-10"]);
    }

    #[test]
    fn the_q_scale_plot_is_drawn_when_runs_measured_it() {
        let dir = std::env::temp_dir().join(format!("robobo-plot-qscale-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let old = vec![series("collect", "a", 0, vec![1.0; 20])];
        let plots = plot_learning_curves(&dir, &old, &PlotOptions::default()).unwrap();
        assert_eq!(plots.q_scale, None, "no run measured max-Q");
        let measured: Vec<RunSeries> = (0..3)
            .map(|seed| RunSeries {
                max_q: (0..20)
                    .map(|e| Some(1.5f64.powi(e) * (seed + 1) as f64))
                    .collect(),
                ..series("collect", "a", seed, vec![1.0; 20])
            })
            .collect();
        let plots = plot_learning_curves(&dir, &measured, &PlotOptions::default()).unwrap();
        let path = plots.q_scale.unwrap();
        assert_eq!(path, dir.join("plots").join("q_scale.png"));
        let image = image::open(&path).unwrap().to_rgb8();
        assert!(image.width() >= 1000, "{}", image.width());
        // The reward's line is drawn in its colour.
        let line = image.pixels().filter(|p| p.0 == [0, 114, 178]).count();
        assert!(line > 500, "{line} pixels of the line");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
