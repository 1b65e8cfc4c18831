//! Reports on finished runs: files a person can open.
//!
//! The input is plain data, one [`RunSeries`] per finished run (the task's primary [`Metric`], with its
//! unit, per training episode and of the final greedy evaluation, and the [`Secondary`] metrics of that
//! evaluation); nothing here knows the simulator, the reward machines or the agent. [`summarise`] turns
//! the runs into one [`Summary`], from which `summary.csv`, `summary.md` and `report.html` are all
//! rendered. [`write_report`] writes everything into one directory:
//!
//! - `summary.csv`, `comparisons.csv` and `summary.md` ([`summarise`], [`write_summary`]): per cell (task
//!   x reward function) the final metric's mean, interquartile mean and percentile bootstrap 95% interval
//!   over seeds; per pair of reward functions on a task the probability of improvement with its
//!   stratified bootstrap interval and the paired difference over shared seeds (Agarwal et al. 2021); the
//!   winner of each task (better than every other: probability of improvement and its CI above 0.5) or no
//!   clear winner; then each
//!   cell's secondary metrics (collisions, deliveries); when the runs carry a [`TimeBreakdown`], where
//!   the time went per cell, also as `time.csv` (machine-dependent, so never in `summary.csv`);
//! - `plots/learning_curve_<task>.png`, `plots/overview.png`, `plots/performance_profiles.png` and, when
//!   the runs measured it, `plots/q_scale.png` (the median max-Q per episode, [`cell_q_scales`])
//!   ([`plot_learning_curves`]), drawn with an embedded font so they render on a machine without fonts;
//! - `report.html` ([`write_html`]): the tables, the plots and each cell's GIF (`gifs/<task>__<reward>.gif`,
//!   written by the runner) when it exists, with relative links only.
//!
//! Every file is written whole or not at all (`atomic-files`), as every other output of the workspace.
//! Plain tables go through [`csv_bytes`]; the plotting helpers ([`render_png`], [`PlotArea`],
//! [`draw_legend`], [`FONT_FAMILY`]) are public so that a study can draw its own figures in the same
//! style.
//!
//! ```
//! use robobo_report::{Metric, ReportOptions, RunSeries, Secondary, write_report};
//! # let dir = std::env::temp_dir().join(format!("robobo-report-doc-{}", std::process::id()));
//! let run = |reward: &str, seed, last| RunSeries {
//!     task: "collect".into(),
//!     reward: reward.into(),
//!     seed,
//!     metric: Metric::new("food_collected", "blocks"),
//!     per_episode: vec![0.0, 1.0, last],
//!     final_metric: last,
//!     secondary: Secondary { collisions_per_episode: 0.5, can_deliver: false, steps_to_deliver: vec![None], task_metric: None },
//!     time: None,
//!     max_q: vec![Some(0.5), Some(2.0), Some(4.0)],
//! };
//! let runs = [run("observation", 0, 4.0), run("observation", 1, 6.0), run("ground_truth", 0, 1.0)];
//! let files = write_report(&dir, &runs, &ReportOptions::default())?;
//! assert_eq!(files.summary.winners[0].reward, "observation");
//! assert!(files.html.is_file() && files.plots.overview.is_file());
//! # std::fs::remove_dir_all(&dir)?;
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used, clippy::panic))]
#![deny(missing_docs)]

mod breakdown;
mod csv_table;
mod error;
mod font;
mod html;
mod plot;
mod qscale;
mod runs;
mod stats;
mod summary;
mod time;

use std::path::{Path, PathBuf};

pub use self::breakdown::{TIME_PARTS, TimeBreakdown};
pub use self::csv_table::csv_bytes;
pub use self::error::{ReportError, ReportErrorKind};
pub use self::font::FAMILY as FONT_FAMILY;
pub use self::html::{gif_path, write_html};
pub use self::plot::{Area as PlotArea, DrawResult, draw_legend, render_png};
pub use self::plot::{
    BAND_DESCRIPTION, LearningCurvePlots, OVERVIEW_TITLE_HEIGHT, PROFILE_DESCRIPTION, PlotOptions,
    plot_learning_curves,
};
pub use self::qscale::{CellQScale, Q_SCALE_EPISODES, cell_q_scales};
pub use self::runs::{Metric, RunSeries, Secondary};
pub use self::stats::{
    ConfidenceInterval, bootstrap_mean_ci, bootstrap_poi_ci, fraction_above, interquartile_mean, mean,
    median, probability_of_improvement, quantile_sorted,
};
pub use self::summary::{
    BOOTSTRAP_RESAMPLES, CONFIDENCE, CellSummary, Comparison, SUCCESS_RATE, SUCCESS_WINDOW,
    SUMMARY_CSV_COLUMNS, SecondaryCell, Summary, SummaryFiles, TaskWinner, episodes_to_success_rate,
    summarise, write_summary,
};
pub use self::time::{CellTime, cell_times, total_time};

/// What [`write_report`] needs beyond the runs.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ReportOptions {
    /// The page title of `report.html`. Default `"robobo-lab grid report"`.
    pub title: String,
    /// The seed of the bootstrap resampling. Default 0.
    pub bootstrap_seed: u64,
    /// How the learning curves are drawn.
    pub plot: PlotOptions,
}

impl Default for ReportOptions {
    fn default() -> Self {
        ReportOptions {
            title: "robobo-lab grid report".to_string(),
            bootstrap_seed: 0,
            plot: PlotOptions::default(),
        }
    }
}

/// Everything [`write_report`] produced.
#[derive(Debug, Clone, PartialEq)]
pub struct ReportFiles {
    /// The statistics behind the tables.
    pub summary: Summary,
    /// `summary.csv` and `summary.md`.
    pub summary_files: SummaryFiles,
    /// The learning-curve PNGs.
    pub plots: LearningCurvePlots,
    /// `report.html`.
    pub html: PathBuf,
}

/// Writes the whole report for `runs` into `dir` (created if needed): the summary files, the plots and
/// the HTML page, each atomically. Same runs and options, same files, whatever the order of `runs`.
///
/// # Errors
/// See [`summarise`], [`write_summary`], [`plot_learning_curves`] and [`write_html`].
pub fn write_report(
    dir: &Path,
    runs: &[RunSeries],
    options: &ReportOptions,
) -> Result<ReportFiles, ReportError> {
    let summary = summarise(runs, options.bootstrap_seed)?;
    let summary_files = write_summary(dir, &summary)?;
    let plots = plot_learning_curves(dir, runs, &options.plot)?;
    let html = write_html(dir, &options.title, &summary, &plots)?;
    Ok(ReportFiles {
        summary,
        summary_files,
        plots,
        html,
    })
}
