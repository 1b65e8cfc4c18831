//! Per-cell statistics over seeds, the winner of each task, and `summary.csv` / `summary.md`.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use super::error::{ReportError, ReportErrorKind};
use super::runs::{Metric, RunSeries, group_by_cell, metric_heading, metric_label};
use super::stats::{
    ConfidenceInterval, bootstrap_mean_ci, bootstrap_poi_ci, interquartile_mean, mean, median,
    probability_of_improvement,
};
use super::time::{CellTime, cell_times, time_csv, time_markdown};
use atomic_files::{create_dir, write as write_atomic};

/// The number of bootstrap resamples behind every confidence interval.
pub const BOOTSTRAP_RESAMPLES: usize = 10_000;
/// The confidence level of every interval.
pub const CONFIDENCE: f64 = 0.95;

/// The final task metric of one cell (task x reward function) over its seeds.
#[derive(Debug, Clone, PartialEq)]
pub struct CellSummary {
    /// The task.
    pub task: String,
    /// The reward function.
    pub reward: String,
    /// The task's primary metric (see [`RunSeries::metric`]).
    pub metric: Metric,
    /// The seeds, ascending.
    pub seeds: Vec<u64>,
    /// The final metric of each seed, in the order of `seeds`.
    pub final_metrics: Vec<f64>,
    /// Mean over seeds.
    pub mean: f64,
    /// Interquartile mean over seeds (see [`interquartile_mean`](super::interquartile_mean)).
    pub iqm: f64,
    /// Median over seeds.
    pub median: f64,
    /// Smallest value.
    pub min: f64,
    /// Largest value.
    pub max: f64,
    /// Percentile bootstrap [`CONFIDENCE`] interval of the mean over seeds.
    pub ci: ConfidenceInterval,
}

impl CellSummary {
    /// The number of seeds.
    pub fn n_seeds(&self) -> usize {
        self.seeds.len()
    }
}

/// The reward function with the highest mean final metric on a task, and whether it is better than every
/// other in the sense the field reports (Agarwal et al. 2021): its probability of improvement over each
/// is above 0.5 with the lower end of its 95% CI above 0.5.
#[derive(Debug, Clone, PartialEq)]
pub struct TaskWinner {
    /// The task.
    pub task: String,
    /// The reward function with the highest mean (the first by name if means tie).
    pub reward: String,
    /// Its mean.
    pub mean: f64,
    /// Its confidence interval.
    pub ci: ConfidenceInterval,
    /// The other reward functions run on this task, by name.
    pub rivals: Vec<String>,
    /// The rivals it is not shown better than: `P(reward > rival)` at most 0.5, or its CI reaching 0.5.
    pub unclear_against: Vec<String>,
    /// Its comparison with each rival (`reward` first), in the order of `rivals`.
    pub against: Vec<Comparison>,
}

impl TaskWinner {
    /// Whether it is better than every rival (and there is at least one).
    pub fn is_clear(&self) -> bool {
        !self.rivals.is_empty() && self.unclear_against.is_empty()
    }

    /// How its row is marked: `winner` when it is better than every other, else `highest mean`.
    pub fn label(&self) -> &'static str {
        if self.is_clear() { "winner" } else { "highest mean" }
    }

    /// One sentence for people: which reward function is better, or that none clearly is.
    pub fn verdict(&self) -> String {
        let head = format!(
            "{} has the highest mean on {} (mean {:.3}, 95% CI [{:.3}, {:.3}])",
            self.reward, self.task, self.mean, self.ci.low, self.ci.high
        );
        let poi = |c: &Comparison| {
            format!(
                "P({} > {}) = {:.2} [{:.2}, {:.2}]",
                c.reward, c.other, c.probability_of_improvement, c.poi_ci.low, c.poi_ci.high
            )
        };
        if self.rivals.is_empty() {
            format!("{head}; it is the only reward function run on this task.")
        } else if self.is_clear() {
            let weakest = (self.against.iter()).min_by(|a, b| a.poi_ci.low.total_cmp(&b.poi_ci.low));
            format!(
                "{head}; better than every other: probability of improvement above 0.5 with its 95% CI above \
                 0.5 (the closest: {}).",
                weakest.map(poi).unwrap_or_default()
            )
        } else {
            let unclear: Vec<String> = (self.against.iter())
                .filter(|c| self.unclear_against.contains(&c.other))
                .map(poi)
                .collect();
            format!(
                "{head}; no clear winner: its probability of improvement is not above 0.5 with its 95% CI \
                 above 0.5 against {} ({}).",
                self.unclear_against.join(", "),
                unclear.join("; ")
            )
        }
    }
}

/// Two reward functions on one task, `reward` against `other`: the probability of improvement over their
/// runs, and the paired difference over the seeds both ran (cells share episode seeds, so a seed's two
/// runs met the same worlds).
#[derive(Debug, Clone, PartialEq)]
pub struct Comparison {
    /// The task.
    pub task: String,
    /// The first reward function.
    pub reward: String,
    /// The second.
    pub other: String,
    /// `P(reward > other)` over their runs' final metrics ([`probability_of_improvement`]).
    pub probability_of_improvement: f64,
    /// Its stratified bootstrap [`CONFIDENCE`] interval ([`bootstrap_poi_ci`]).
    pub poi_ci: ConfidenceInterval,
    /// The seeds both ran.
    pub paired_seeds: usize,
    /// The mean over those seeds of `reward`'s final metric minus `other`'s, with its percentile bootstrap
    /// interval over seeds; `None` without shared seeds.
    pub paired_difference: Option<(f64, ConfidenceInterval)>,
}

impl Comparison {
    /// Whether `reward` is better: the probability of improvement above 0.5 and its CI's lower end too.
    pub fn is_better(&self) -> bool {
        self.probability_of_improvement > 0.5 && self.poi_ci.low > 0.5
    }

    /// The same comparison seen from `other`: `P(other > reward) = 1 - P(reward > other)` (its interval
    /// mirrored), the difference negated.
    pub fn flipped(&self) -> Comparison {
        Comparison {
            task: self.task.clone(),
            reward: self.other.clone(),
            other: self.reward.clone(),
            probability_of_improvement: 1.0 - self.probability_of_improvement,
            poi_ci: ConfidenceInterval {
                low: 1.0 - self.poi_ci.high,
                high: 1.0 - self.poi_ci.low,
            },
            paired_seeds: self.paired_seeds,
            paired_difference: self.paired_difference.map(|(d, ci)| {
                (
                    -d,
                    ConfidenceInterval {
                        low: -ci.high,
                        high: -ci.low,
                    },
                )
            }),
        }
    }
}

/// A cell's secondary task metrics over its seeds (greedy evaluation).
#[derive(Debug, Clone, PartialEq)]
pub struct SecondaryCell {
    /// The task.
    pub task: String,
    /// The reward function.
    pub reward: String,
    /// The number of seeds.
    pub seeds: usize,
    /// Collisions per evaluation episode, the mean over seeds (lower is better).
    pub collisions_per_episode: f64,
    /// For a task where a block can be delivered: episodes that delivered and evaluation episodes in all.
    pub delivered: Option<(usize, usize)>,
    /// The median step of delivery over the episodes that delivered (lower is better).
    pub median_steps_to_deliver: Option<f64>,
    /// The task's own secondary metric (see [`super::Secondary::task_metric`]): the metric and the mean
    /// over seeds of each run's evaluation mean (higher is better).
    pub task_metric: Option<(super::Metric, f64)>,
    /// For a task whose per-episode metric is a 0/1 success: the runs whose training success rate (the
    /// mean over [`SUCCESS_WINDOW`] episodes) reached [`SUCCESS_RATE`], and the median over those runs
    /// of the episode at which it first did (lower is better).
    pub episodes_to_success_rate: Option<(usize, Option<f64>)>,
}

/// The success rate [`SecondaryCell::episodes_to_success_rate`] waits for.
pub const SUCCESS_RATE: f64 = 0.8;
/// The training episodes its rate is the mean over.
pub const SUCCESS_WINDOW: usize = 20;

/// The 1-based training episode at which the mean of the last [`SUCCESS_WINDOW`] episodes' 0/1 metric
/// first reaches [`SUCCESS_RATE`], `None` if it never does (or the run is shorter than the window).
pub fn episodes_to_success_rate(per_episode: &[f64]) -> Option<usize> {
    let mut sum = 0.0;
    for (i, &x) in per_episode.iter().enumerate() {
        sum += x;
        if i >= SUCCESS_WINDOW {
            sum -= per_episode[i - SUCCESS_WINDOW];
        }
        // A small tolerance, so that 16 of 20 counts as 0.8 despite rounding in the running sum.
        if i + 1 >= SUCCESS_WINDOW && sum / SUCCESS_WINDOW as f64 >= SUCCESS_RATE - 1e-9 {
            return Some(i + 1);
        }
    }
    None
}

/// Every cell's statistics and every task's winner, in name order: what both `summary.md` and
/// `report.html` are rendered from.
#[derive(Debug, Clone, PartialEq)]
pub struct Summary {
    /// One entry per cell, by task then reward function name.
    pub cells: Vec<CellSummary>,
    /// Each cell's secondary metrics, in the order of `cells`.
    pub secondary: Vec<SecondaryCell>,
    /// One entry per task, by name.
    pub winners: Vec<TaskWinner>,
    /// Every pair of reward functions run on a task, by task and then names (the first name first).
    pub comparisons: Vec<Comparison>,
    /// The seed of the bootstrap resampling.
    pub bootstrap_seed: u64,
    /// Where the time went, per cell with a measured breakdown (empty when no run has one).
    pub time: Vec<CellTime>,
    /// The Q-values' scale, per cell whose runs measured it (empty when no run measured it).
    pub q_scale: Vec<super::qscale::CellQScale>,
}

impl Summary {
    /// The tasks, by name.
    pub fn tasks(&self) -> impl Iterator<Item = &str> {
        self.winners.iter().map(|w| w.task.as_str())
    }

    /// The cells of one task, by reward function name.
    pub fn cells_of<'a>(&'a self, task: &'a str) -> impl Iterator<Item = &'a CellSummary> {
        self.cells.iter().filter(move |c| c.task == task)
    }

    /// The secondary metrics of one task's cells, by reward function name.
    pub fn secondary_of<'a>(&'a self, task: &'a str) -> impl Iterator<Item = &'a SecondaryCell> {
        self.secondary.iter().filter(move |c| c.task == task)
    }

    /// The winner of one task.
    pub fn winner(&self, task: &str) -> Option<&TaskWinner> {
        self.winners.iter().find(|w| w.task == task)
    }

    /// The pairwise comparisons of one task's reward functions.
    pub fn comparisons_of<'a>(&'a self, task: &'a str) -> impl Iterator<Item = &'a Comparison> {
        self.comparisons.iter().filter(move |c| c.task == task)
    }
}

/// Summarises finished runs: per cell, the final metric's mean, IQM, median, range and a percentile
/// bootstrap 95% interval of the mean over seeds ([`BOOTSTRAP_RESAMPLES`] resamples); per task, the
/// winner. Each cell's resampling stream is seeded from `bootstrap_seed` and the cell's names, so a
/// cell's interval depends neither on the order of `runs` nor on which other cells are present (a merged
/// report equals the unsharded one).
///
/// # Errors
/// [`ReportErrorKind::NoRuns`] for no runs; [`ReportErrorKind::InvalidRun`] or
/// [`ReportErrorKind::DuplicateRun`] naming the run at fault.
pub fn summarise(runs: &[RunSeries], bootstrap_seed: u64) -> Result<Summary, ReportError> {
    let grouped = group_by_cell(runs)?;
    let mut cells = Vec::with_capacity(grouped.len());
    let mut secondary = Vec::with_capacity(grouped.len());
    let delivers = |task: &str| {
        (runs.iter()).any(|r| {
            r.task == task
                && (r.secondary.can_deliver || r.secondary.steps_to_deliver.iter().any(Option::is_some))
        })
    };
    // A task whose every training episode scored 0 or 1 has a success rate to wait for.
    let binary = |task: &str| {
        let mut values = (runs.iter().filter(|r| r.task == task)).flat_map(|r| &r.per_episode);
        let mut any = false;
        values.all(|&x| {
            any = true;
            x == 0.0 || x == 1.0
        }) && any
    };
    for ((task, reward), runs) in &grouped {
        secondary.push(secondary_cell(task, reward, runs, delivers(task), binary(task)));
        let final_metrics: Vec<f64> = runs.iter().map(|r| r.final_metric).collect();
        let seed = cell_seed(bootstrap_seed, task, reward);
        // The grouping guarantees at least one finite value per cell, so these are all `Some`.
        let stats = (|| {
            Some((
                mean(&final_metrics)?,
                interquartile_mean(&final_metrics)?,
                median(&final_metrics)?,
                bootstrap_mean_ci(&final_metrics, CONFIDENCE, BOOTSTRAP_RESAMPLES, seed)?,
            ))
        })();
        let Some((mean, iqm, median, ci)) = stats else {
            return Err(ReportErrorKind::NoRuns.into());
        };
        cells.push(CellSummary {
            task: task.clone(),
            reward: reward.clone(),
            metric: runs[0].metric.clone(),
            seeds: runs.iter().map(|r| r.seed).collect(),
            min: final_metrics.iter().copied().fold(f64::INFINITY, f64::min),
            max: final_metrics.iter().copied().fold(f64::NEG_INFINITY, f64::max),
            final_metrics,
            mean,
            iqm,
            median,
            ci,
        });
    }
    let comparisons = comparisons(&cells, bootstrap_seed);
    let winners = winners(&cells, &comparisons);
    Ok(Summary {
        cells,
        secondary,
        winners,
        comparisons,
        bootstrap_seed,
        time: cell_times(runs),
        q_scale: super::qscale::cell_q_scales(runs),
    })
}

/// A cell's secondary metrics; `delivers`: whether the task has deliveries to count (see
/// [`super::Secondary::can_deliver`]).
fn secondary_cell(
    task: &str,
    reward: &str,
    runs: &[&RunSeries],
    delivers: bool,
    binary: bool,
) -> SecondaryCell {
    let collisions = runs
        .iter()
        .map(|r| r.secondary.collisions_per_episode)
        .sum::<f64>()
        / runs.len().max(1) as f64;
    let episodes: Vec<Option<u32>> = (runs.iter())
        .flat_map(|r| r.secondary.steps_to_deliver.iter().copied())
        .collect();
    let mut steps: Vec<f64> = episodes.iter().flatten().map(|&s| f64::from(s)).collect();
    steps.sort_by(f64::total_cmp);
    let episodes_to_success_rate = binary.then(|| {
        let reached: Vec<f64> = (runs.iter())
            .filter_map(|r| episodes_to_success_rate(&r.per_episode))
            .map(|e| e as f64)
            .collect();
        (reached.len(), median(&reached))
    });
    let task_metric = runs
        .first()
        .and_then(|r| r.secondary.task_metric.as_ref())
        .map(|(metric, _)| {
            let values: Vec<f64> = (runs.iter())
                .filter_map(|r| r.secondary.task_metric.as_ref().map(|(_, v)| *v))
                .collect();
            (
                metric.clone(),
                values.iter().sum::<f64>() / values.len().max(1) as f64,
            )
        });
    SecondaryCell {
        task_metric,
        task: task.to_string(),
        reward: reward.to_string(),
        seeds: runs.len(),
        collisions_per_episode: collisions,
        delivered: delivers.then_some((steps.len(), episodes.len())),
        median_steps_to_deliver: if delivers { median(&steps) } else { None },
        episodes_to_success_rate,
    }
}

/// A cell's bootstrap seed: `bootstrap_seed` mixed with a 64-bit FNV-1a hash of its names, stable
/// across platforms and Rust versions (unlike `std`'s hasher).
fn cell_seed(bootstrap_seed: u64, task: &str, reward: &str) -> u64 {
    let mut hash: u64 = 0xcbf2_9ce4_8422_2325;
    for byte in task.bytes().chain([0x1f]).chain(reward.bytes()) {
        hash ^= u64::from(byte);
        hash = hash.wrapping_mul(0x0000_0100_0000_01b3);
    }
    bootstrap_seed ^ hash
}

/// The cells of each task, in order.
fn by_task(cells: &[CellSummary]) -> Vec<&[CellSummary]> {
    let mut groups = Vec::new();
    let mut start = 0;
    while start < cells.len() {
        let task = &cells[start].task;
        let end = start + cells[start..].iter().take_while(|c| &c.task == task).count();
        groups.push(&cells[start..end]);
        start = end;
    }
    groups
}

/// Every pair of cells of a task (`a` before `b` by name).
fn comparisons(cells: &[CellSummary], bootstrap_seed: u64) -> Vec<Comparison> {
    let mut out = Vec::new();
    for group in by_task(cells) {
        for (i, a) in group.iter().enumerate() {
            for b in &group[i + 1..] {
                out.push(compare(a, b, bootstrap_seed));
            }
        }
    }
    out
}

fn compare(a: &CellSummary, b: &CellSummary, bootstrap_seed: u64) -> Comparison {
    let seed = cell_seed(
        bootstrap_seed,
        &a.task,
        &format!("{}\u{1f}{}", a.reward, b.reward),
    );
    // Both cells have at least one finite value (the grouping checks), so these are `Some`.
    let poi = probability_of_improvement(&a.final_metrics, &b.final_metrics).unwrap_or(0.5);
    let poi_ci = bootstrap_poi_ci(
        &a.final_metrics,
        &b.final_metrics,
        CONFIDENCE,
        BOOTSTRAP_RESAMPLES,
        seed,
    )
    .unwrap_or(ConfidenceInterval { low: 0.0, high: 1.0 });
    let differences: Vec<f64> = (a.seeds.iter().zip(&a.final_metrics))
        .filter_map(|(seed, x)| {
            let j = b.seeds.iter().position(|s| s == seed)?;
            Some(x - b.final_metrics[j])
        })
        .collect();
    let paired_difference = mean(&differences).and_then(|d| {
        let ci = bootstrap_mean_ci(&differences, CONFIDENCE, BOOTSTRAP_RESAMPLES, seed ^ 0x5eed)?;
        Some((d, ci))
    });
    Comparison {
        task: a.task.clone(),
        reward: a.reward.clone(),
        other: b.reward.clone(),
        probability_of_improvement: poi,
        poi_ci,
        paired_seeds: differences.len(),
        paired_difference,
    }
}

fn winners(cells: &[CellSummary], comparisons: &[Comparison]) -> Vec<TaskWinner> {
    let mut winners = Vec::new();
    for group in by_task(cells) {
        let task = &group[0].task;
        // The first cell by name among those with the highest mean.
        let best = group
            .iter()
            .fold(&group[0], |best, c| if c.mean > best.mean { c } else { best });
        let rivals: Vec<&CellSummary> = group.iter().filter(|c| c.reward != best.reward).collect();
        // Each rival's comparison, seen from the best cell.
        let against: Vec<Comparison> = (rivals.iter())
            .filter_map(|rival| {
                (comparisons.iter().filter(|c| &c.task == task)).find_map(|c| {
                    if c.reward == best.reward && c.other == rival.reward {
                        Some(c.clone())
                    } else if c.reward == rival.reward && c.other == best.reward {
                        Some(c.flipped())
                    } else {
                        None
                    }
                })
            })
            .collect();
        winners.push(TaskWinner {
            task: task.clone(),
            reward: best.reward.clone(),
            mean: best.mean,
            ci: best.ci,
            rivals: rivals.iter().map(|c| c.reward.clone()).collect(),
            unclear_against: (against.iter())
                .filter(|c| !c.is_better())
                .map(|c| c.other.clone())
                .collect(),
            against,
        });
    }
    winners
}

/// The files [`write_summary`] wrote.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SummaryFiles {
    /// `summary.csv`: one row per cell.
    pub csv: PathBuf,
    /// `summary.md`: one table per task, winners marked.
    pub markdown: PathBuf,
    /// `comparisons.csv`: every pair of reward functions per task (probability of improvement, paired
    /// difference).
    pub comparisons: PathBuf,
    /// `time.csv`: where the time went per cell, when the runs measured it.
    pub time: Option<PathBuf>,
}

/// One row of `summary.csv`: a cell's statistics, the columns of [`SUMMARY_CSV_COLUMNS`].
#[derive(serde::Serialize)]
struct SummaryRow<'a> {
    task: &'a str,
    reward: &'a str,
    metric: &'a str,
    metric_unit: &'a str,
    n_seeds: usize,
    mean: f64,
    iqm: f64,
    median: f64,
    min: f64,
    max: f64,
    ci95_low: f64,
    ci95_high: f64,
    winner: bool,
    clear_winner: bool,
}

/// The columns of `summary.csv`, in order.
pub const SUMMARY_CSV_COLUMNS: [&str; 14] = [
    "task",
    "reward",
    "metric",
    "metric_unit",
    "n_seeds",
    "mean",
    "iqm",
    "median",
    "min",
    "max",
    "ci95_low",
    "ci95_high",
    "winner",
    "clear_winner",
];

/// Writes `dir/summary.csv` (one row per cell, the columns of [`SUMMARY_CSV_COLUMNS`], numbers at full
/// precision; `clear_winner`: better than every other reward function of its task), `dir/comparisons.csv`
/// and `dir/summary.md` (a table per task, the highest mean in bold, the verdict and the pairwise
/// comparisons), each atomically. Creates `dir` if needed.
///
/// # Errors
/// [`ReportErrorKind::Io`] naming the file.
pub fn write_summary(dir: &Path, summary: &Summary) -> Result<SummaryFiles, ReportError> {
    create_dir(dir)?;
    let files = SummaryFiles {
        csv: dir.join("summary.csv"),
        markdown: dir.join("summary.md"),
        comparisons: dir.join("comparisons.csv"),
        time: (!summary.time.is_empty()).then(|| dir.join("time.csv")),
    };
    write_atomic(&files.csv, &summary_csv(summary)?)?;
    write_atomic(&files.comparisons, &comparisons_csv(summary)?)?;
    write_atomic(&files.markdown, summary_markdown(summary).as_bytes())?;
    if let Some(time) = &files.time {
        write_atomic(time, &time_csv(&summary.time)?)?;
    }
    Ok(files)
}

/// The bytes of `summary.csv`, written by the csv crate from [`SummaryRow`]s.
pub(crate) fn summary_csv(summary: &Summary) -> Result<Vec<u8>, ReportError> {
    let rows: Vec<SummaryRow> = (summary.cells.iter())
        .map(|c| {
            let winner = summary.winner(&c.task).filter(|w| w.reward == c.reward);
            SummaryRow {
                task: &c.task,
                reward: &c.reward,
                metric: &c.metric.name,
                metric_unit: &c.metric.unit,
                n_seeds: c.n_seeds(),
                mean: c.mean,
                iqm: c.iqm,
                median: c.median,
                min: c.min,
                max: c.max,
                ci95_low: c.ci.low,
                ci95_high: c.ci.high,
                winner: winner.is_some(),
                clear_winner: winner.is_some_and(TaskWinner::is_clear),
            }
        })
        .collect();
    crate::csv_table::csv_bytes(&rows).map_err(|e| {
        ReportErrorKind::Table {
            path: PathBuf::from("summary.csv"),
            message: e.to_string(),
        }
        .into()
    })
}

/// The pairwise comparisons of a task as a Markdown table (empty with fewer than two reward functions).
fn comparison_markdown(summary: &Summary, task: &str) -> String {
    let mut out = String::new();
    for c in summary.comparisons_of(task) {
        if out.is_empty() {
            out.push_str(
                "\n| X vs Y | P(X > Y) | 95% CI | better | paired seeds | mean X - Y | 95% CI |\n\
                 | --- | ---: | --- | --- | ---: | ---: | --- |\n",
            );
        }
        let (better, paired, paired_ci) = comparison_cells(c);
        let _ = writeln!(
            out,
            "| {} vs {} | {:.2} | [{:.2}, {:.2}] | {better} | {} | {paired} | {paired_ci} |",
            c.reward, c.other, c.probability_of_improvement, c.poi_ci.low, c.poi_ci.high, c.paired_seeds
        );
    }
    out
}

/// A comparison's verdict (`X`, `Y` or `neither`), paired difference and its interval, as table text.
pub(crate) fn comparison_cells(c: &Comparison) -> (String, String, String) {
    let better = if c.is_better() {
        c.reward.clone()
    } else if c.flipped().is_better() {
        c.other.clone()
    } else {
        "neither".to_string()
    };
    match c.paired_difference {
        Some((d, ci)) => (
            better,
            format!("{d:.3}"),
            format!("[{:.3}, {:.3}]", ci.low, ci.high),
        ),
        None => (better, "-".to_string(), "-".to_string()),
    }
}

/// A Q-scale row's figures as both tables show them: max-Q at episodes 50, 100, 200, the last, the peak.
pub(crate) fn q_scale_cells(c: &super::qscale::CellQScale) -> [String; 5] {
    [c.at[0], c.at[1], c.at[2], c.last, c.peak].map(scale_number)
}

/// One row of `comparisons.csv`.
#[derive(serde::Serialize)]
struct ComparisonRow<'a> {
    task: &'a str,
    reward: &'a str,
    other: &'a str,
    probability_of_improvement: f64,
    poi_ci95_low: f64,
    poi_ci95_high: f64,
    better: String,
    paired_seeds: usize,
    paired_difference: Option<f64>,
    paired_ci95_low: Option<f64>,
    paired_ci95_high: Option<f64>,
}

/// The bytes of `comparisons.csv`: a row per pair of reward functions per task.
pub(crate) fn comparisons_csv(summary: &Summary) -> Result<Vec<u8>, ReportError> {
    let rows: Vec<ComparisonRow> = (summary.comparisons.iter())
        .map(|c| ComparisonRow {
            task: &c.task,
            reward: &c.reward,
            other: &c.other,
            probability_of_improvement: c.probability_of_improvement,
            poi_ci95_low: c.poi_ci.low,
            poi_ci95_high: c.poi_ci.high,
            better: comparison_cells(c).0,
            paired_seeds: c.paired_seeds,
            paired_difference: c.paired_difference.map(|p| p.0),
            paired_ci95_low: c.paired_difference.map(|p| p.1.low),
            paired_ci95_high: c.paired_difference.map(|p| p.1.high),
        })
        .collect();
    crate::csv_table::csv_bytes(&rows).map_err(|e| {
        ReportErrorKind::Table {
            path: PathBuf::from("comparisons.csv"),
            message: e.to_string(),
        }
        .into()
    })
}

/// A cell's episodes to the success rate as table text: `124 (9/10)`, `- (0/10)`.
pub(crate) fn success_rate_cell(c: &SecondaryCell) -> String {
    match c.episodes_to_success_rate {
        Some((reached, median)) => format!(
            "{} ({reached}/{})",
            median.map_or_else(|| "-".to_string(), |m| format!("{m:.0}")),
            c.seeds
        ),
        None => "-".to_string(),
    }
}

/// A number of any size for a table: 3 significant digits below 1000, whole above.
pub(crate) fn scale_number(value: Option<f64>) -> String {
    match value {
        Some(v) if v.abs() >= 1000.0 => format!("{v:.0}"),
        Some(v) if v.abs() >= 10.0 => format!("{v:.1}"),
        Some(v) => format!("{v:.2}"),
        None => "-".to_string(),
    }
}

/// What the Q-scale table shows, for summary.md and report.html.
pub(crate) const Q_SCALE_DESCRIPTION: &str = "max-Q: after each training episode, the mean over the run's probe set \
     (256 observations of random-policy episodes, fixed per seed) of the online network's largest Q-value; \
     the median over seeds at episodes 50, 100, 200 and the last, and of each run's largest. A value far \
     beyond the discounted bound of the rewards (r_max / (1 - gamma)) is a diverging learner";

/// The Q-scale section of `summary.md`, when the runs measured it.
fn q_scale_markdown(out: &mut String, summary: &Summary) {
    if summary.q_scale.is_empty() {
        return;
    }
    let _ = writeln!(
        out,
        "\n## Q-value scale\n\n{Q_SCALE_DESCRIPTION}. Plot: `plots/q_scale.png`.\n\n| task | reward | seeds | \
         max-Q @50 | @100 | @200 | last | peak |\n| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: |"
    );
    for c in &summary.q_scale {
        let _ = writeln!(
            out,
            "| {} | {} | {} | {} |",
            c.task,
            c.reward,
            c.seeds,
            q_scale_cells(c).join(" | ")
        );
    }
}

/// The text of `summary.md`.
pub(crate) fn summary_markdown(summary: &Summary) -> String {
    let mut out = String::from("# Grid summary\n\n");
    let _ = writeln!(
        out,
        "The final task metric of each cell (greedy evaluation after training) over seeds; higher is \
         better. IQM: interquartile mean (Agarwal et al. 2021, fractional weights for small n). 95% CI: \
         percentile bootstrap interval of the mean over seeds, {BOOTSTRAP_RESAMPLES} resamples, bootstrap \
         seed {}. In bold: the highest mean, labelled the winner only when it is one (else: highest mean). It is better than another reward function when its \
         probability of improvement P(X > Y) (the chance that a run of X ends above a run of Y, ties \
         counting half; Agarwal et al. 2021) is above 0.5 and its 95% CI (stratified bootstrap) is above \
         0.5 too; a winner is better than every other, otherwise there is no clear winner. Paired \
         difference: over the seeds both ran (the same training and evaluation worlds), the mean of X's \
         final metric minus Y's, with its bootstrap CI over seeds.",
        summary.bootstrap_seed
    );
    for winner in &summary.winners {
        let task = winner.task.as_str();
        let Some(metric) = summary.cells_of(task).next().map(|c| &c.metric) else {
            continue;
        };
        let (label, unit) = metric_label(metric);
        let unit = unit.map(|u| format!(", {u}")).unwrap_or_default();
        let _ = writeln!(out, "\n## {task}: {label} (`{}`{unit})\n", metric.name);
        out.push_str("| reward | seeds | mean | IQM | 95% CI | median | min | max |\n");
        out.push_str("| --- | ---: | ---: | ---: | --- | ---: | ---: | ---: |\n");
        for c in summary.cells_of(task) {
            let name = if c.reward == winner.reward {
                format!("**{}** ({})", c.reward, winner.label())
            } else {
                c.reward.clone()
            };
            let _ = writeln!(
                out,
                "| {name} | {} | {:.3} | {:.3} | [{:.3}, {:.3}] | {:.3} | {:.3} | {:.3} |",
                c.n_seeds(),
                c.mean,
                c.iqm,
                c.ci.low,
                c.ci.high,
                c.median,
                c.min,
                c.max
            );
        }
        let _ = writeln!(out, "\n{}", winner.verdict());
        out.push_str(&comparison_markdown(summary, task));
    }
    q_scale_markdown(&mut out, summary);
    out.push_str(
        "\n## Secondary task metrics (greedy evaluation)\n\nCollisions: agent steps in contact with a wall or \
         obstacle, per episode, mean over seeds (lower is better). A task's own secondary metric (explore: \
         distance without collision): the mean over seeds of each run's evaluation mean (higher is \
         better). Steps to deliver: median over the \
         evaluation episodes that delivered (lower is better). Episodes to a success rate (tasks whose \
         metric is a 0/1 success): the first training episode at which the mean of the last 20 reached \
         it, the median over the runs that did, and how many did (lower is better).\n",
    );
    for task in summary.tasks() {
        let cells: Vec<&SecondaryCell> = summary.secondary_of(task).collect();
        let delivers = cells.iter().any(|c| c.delivered.is_some());
        let success = cells.iter().any(|c| c.episodes_to_success_rate.is_some());
        let own = cells
            .iter()
            .find_map(|c| c.task_metric.as_ref().map(|(m, _)| metric_heading(m)));
        let _ = write!(out, "\n### {task}\n\n| reward | seeds | collisions / episode |");
        if let Some(heading) = &own {
            let _ = write!(out, " {heading} |");
        }
        out.push_str(if delivers {
            " delivered | steps to deliver |"
        } else {
            ""
        });
        if success {
            let _ = write!(
                out,
                " episodes to a {SUCCESS_RATE} success rate (median; runs reaching it) |"
            );
        }
        let columns = 3 + 2 * usize::from(delivers) + usize::from(success) + usize::from(own.is_some());
        let _ = writeln!(out, "\n| --- |{}", " ---: |".repeat(columns - 1));
        for c in cells {
            let _ = write!(
                out,
                "| {} | {} | {:.2} |",
                c.reward, c.seeds, c.collisions_per_episode
            );
            if own.is_some() {
                let value = c
                    .task_metric
                    .as_ref()
                    .map_or_else(|| "-".to_string(), |(_, v)| format!("{v:.2}"));
                let _ = write!(out, " {value} |");
            }
            if delivers {
                let (done, all) = c.delivered.unwrap_or((0, 0));
                let median =
                    (c.median_steps_to_deliver).map_or_else(|| "-".to_string(), |m| format!("{m:.0}"));
                let _ = write!(out, " {done}/{all} | {median} |");
            }
            if success {
                let _ = write!(out, " {} |", success_rate_cell(c));
            }
            out.push('\n');
        }
    }
    out.push_str(&time_markdown(&summary.time));
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::runs::tests::run;

    fn cell<'a>(s: &'a Summary, task: &str, reward: &str) -> &'a CellSummary {
        s.cells
            .iter()
            .find(|c| c.task == task && c.reward == reward)
            .unwrap()
    }

    #[test]
    fn a_cell_summary_has_hand_computed_statistics() {
        // Seeds 0..8 with final metrics 1..8, given out of order.
        let runs: Vec<RunSeries> = [5, 2, 7, 0, 3, 6, 1, 4]
            .iter()
            .map(|&s| run("collect", "observation", s, (s + 1) as f64))
            .collect();
        let s = summarise(&runs, 0).unwrap();
        let c = cell(&s, "collect", "observation");
        assert_eq!(c.seeds, [0, 1, 2, 3, 4, 5, 6, 7]);
        assert_eq!(c.final_metrics, [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0]);
        assert_eq!((c.mean, c.iqm, c.median, c.min, c.max), (4.5, 4.5, 4.5, 1.0, 8.0));
        // The mean of 8 values from 1..8: the CI is a narrower range around 4.5 (std of the mean 0.81).
        assert!(
            c.ci.low > 2.5 && c.ci.low < 4.0 && c.ci.high > 5.0 && c.ci.high < 6.5,
            "{:?}",
            c.ci
        );
    }

    #[test]
    fn the_highest_mean_wins_only_when_it_is_better_than_every_other() {
        let mut runs = Vec::new();
        for seed in 0..6 {
            let jitter = seed as f64 * 0.1;
            runs.push(run("collect", "ground_truth", seed, 1.0 + jitter));
            runs.push(run("collect", "observation", seed, 5.0 + jitter));
            runs.push(run("collect", "state_machine", seed, 0.5 + jitter));
            // On avoid two rewards are close: observation's mean 2.25 beats ground_truth's 2.0, but a
            // run of it ends above one of ground_truth's only with probability 0.625, not clearly.
            runs.push(run(
                "avoid",
                "ground_truth",
                seed,
                if seed % 2 == 0 { 1.0 } else { 3.0 },
            ));
            runs.push(run(
                "avoid",
                "observation",
                seed,
                if seed % 2 == 0 { 1.5 } else { 3.0 },
            ));
        }
        let s = summarise(&runs, 3).unwrap();
        assert_eq!(s.tasks().collect::<Vec<_>>(), ["avoid", "collect"]);

        let collect = s.winner("collect").unwrap();
        assert_eq!(collect.reward, "observation");
        assert!((collect.mean - 5.25).abs() < 1e-12);
        assert_eq!(collect.rivals, ["ground_truth", "state_machine"]);
        assert!(collect.is_clear(), "{collect:?}");
        // Every run of observation ends above every run of the others: P = 1, and so is every resample.
        for c in &collect.against {
            assert_eq!(c.reward, "observation");
            assert_eq!(
                (c.probability_of_improvement, c.poi_ci.low, c.poi_ci.high),
                (1.0, 1.0, 1.0)
            );
        }
        assert_eq!(s.comparisons_of("collect").count(), 3);

        let avoid = s.winner("avoid").unwrap();
        assert_eq!(avoid.reward, "observation");
        assert_eq!(avoid.mean, 2.25);
        assert_eq!(avoid.unclear_against, ["ground_truth"]);
        assert!(!avoid.is_clear());
        // Of the 36 pairs: 1.5 > 1 (9), 3 > 1 (9), 3 = 3 (9, half each), 1.5 < 3 (9): 22.5 / 36.
        let c = &avoid.against[0];
        assert_eq!(
            (c.other.as_str(), c.probability_of_improvement),
            ("ground_truth", 0.625)
        );
        assert!(c.poi_ci.low < 0.5 && c.poi_ci.high > 0.625, "{c:?}");
        // Paired by seed: 1.5 - 1 on even seeds, 3 - 3 on odd ones.
        let (difference, _) = c.paired_difference.unwrap();
        assert_eq!((c.paired_seeds, difference), (6, 0.25));
        // The stored pair is ground_truth vs observation (by name), the winner's view its mirror.
        let stored = s.comparisons_of("avoid").next().unwrap();
        assert_eq!(stored.reward, "ground_truth");
        assert_eq!(stored.probability_of_improvement, 0.375);
        assert_eq!(stored.flipped(), *c);
        assert!(
            avoid.verdict().contains(
                "no clear winner: its probability of improvement is not above 0.5 with its 95% CI above \
                 0.5 against ground_truth (P(observation > ground_truth) = 0.62 ["
            ),
            "{}",
            avoid.verdict()
        );
        // The table marks the highest mean, but calls it the winner only where it is one.
        assert_eq!(
            (avoid.label(), s.winner("collect").unwrap().label()),
            ("highest mean", "winner")
        );
        let md = summary_markdown(&s);
        assert!(md.contains("| **observation** (highest mean) | 6 |"), "{md}");
        assert_eq!(md.matches("(winner)").count(), 1, "{md}");
    }

    #[test]
    fn ties_go_to_the_first_name_and_are_never_clear() {
        let runs = vec![
            run("t", "b", 0, 2.0),
            run("t", "a", 0, 2.0),
            run("t", "c", 0, 1.0),
        ];
        let s = summarise(&runs, 0).unwrap();
        let w = s.winner("t").unwrap();
        assert_eq!(
            (w.reward.as_str(), w.unclear_against.clone()),
            ("a", vec!["b".to_string()])
        );
        assert!(!w.is_clear());
        let alone = summarise(&[run("t", "a", 0, 2.0)], 0).unwrap();
        assert!(!alone.winners[0].is_clear());
        assert!(
            alone.winners[0]
                .verdict()
                .ends_with("the only reward function run on this task.")
        );
    }

    #[test]
    fn a_cell_does_not_depend_on_run_order_or_on_other_cells() {
        let cell_runs: Vec<RunSeries> = (0..7)
            .map(|s| run("collect", "observation", s, (s * s) as f64))
            .collect();
        let mut all = cell_runs.clone();
        all.extend((0..7).map(|s| run("avoid", "ground_truth", s, s as f64)));
        all.reverse();
        let alone = summarise(&cell_runs, 11).unwrap();
        let mixed = summarise(&all, 11).unwrap();
        assert_eq!(alone.cells[0], *cell(&mixed, "collect", "observation"));
        let other_seed = summarise(&cell_runs, 12).unwrap();
        assert_ne!(alone.cells[0].ci, other_seed.cells[0].ci);
    }

    #[test]
    fn summary_files_have_one_row_per_cell_and_mark_the_winner() {
        let runs = vec![
            run("collect", "ground_truth", 0, 1.0),
            run("collect", "ground_truth", 1, 1.0),
            run("collect", "observation", 0, 4.0),
            run("collect", "observation", 1, 6.0),
        ];
        let s = summarise(&runs, 0).unwrap();
        let csv = summary_csv(&s);
        // Hand-computed: observation's resample means of [4, 6] are 4, 5, 6 (1/4, 1/2, 1/4): CI [4, 6].
        assert_eq!(
            String::from_utf8(csv.unwrap()).unwrap(),
            "task,reward,metric,metric_unit,n_seeds,mean,iqm,median,min,max,ci95_low,ci95_high,winner,\
             clear_winner\n\
             collect,ground_truth,food_collected,blocks,2,1.0,1.0,1.0,1.0,1.0,1.0,1.0,false,false\n\
             collect,observation,food_collected,blocks,2,5.0,5.0,5.0,4.0,6.0,4.0,6.0,true,true\n"
        );
        let md = summary_markdown(&s);
        assert!(
            md.contains("\n## collect: food collected (`food_collected`, blocks)\n"),
            "{md}"
        );
        assert!(
            md.contains(
                "| **observation** (winner) | 2 | 5.000 | 5.000 | [4.000, 6.000] | 5.000 | 4.000 | 6.000 |"
            ),
            "{md}"
        );
        assert!(
            md.contains("| ground_truth | 2 | 1.000 | 1.000 | [1.000, 1.000] |"),
            "{md}"
        );
        assert!(
            md.contains(
                "observation has the highest mean on collect (mean 5.000, 95% CI [4.000, 6.000]); better \
                 than every other"
            ),
            "{md}"
        );
        // Paired by seed: 1 - 4 and 1 - 6, mean -4; the resampled means of [-3, -5] span [-5, -3].
        assert!(
            md.contains(
                "| ground_truth vs observation | 0.00 | [0.00, 0.00] | observation | 2 | -4.000 | [-5.000, -3.000] |"
            ),
            "{md}"
        );
        assert_eq!(
            String::from_utf8(comparisons_csv(&s).unwrap()).unwrap(),
            "task,reward,other,probability_of_improvement,poi_ci95_low,poi_ci95_high,better,paired_seeds,\
             paired_difference,paired_ci95_low,paired_ci95_high\n\
             collect,ground_truth,observation,0.0,0.0,0.0,observation,2,-4.0,-5.0,-3.0\n"
        );
    }

    #[test]
    fn episodes_to_a_success_rate_count_full_windows_only() {
        // 20 failures, then successes: the window of episodes 21..40 is the first with 16 of 20.
        let mut episodes = vec![0.0; 20];
        episodes.extend(vec![1.0; 30]);
        assert_eq!(episodes_to_success_rate(&episodes), Some(36));
        // Successes from the start: the first full window, episode 20.
        assert_eq!(episodes_to_success_rate(&[1.0; 25]), Some(20));
        // 15 of every 20 (0.75) never reaches 0.8; a run shorter than the window never counts.
        let three_of_four: Vec<f64> = (0..100).map(|i| f64::from(u8::from(i % 4 != 0))).collect();
        assert_eq!(episodes_to_success_rate(&three_of_four), None);
        assert_eq!(episodes_to_success_rate(&[1.0; 19]), None);

        // In a summary: only for a task whose every training episode is 0 or 1.
        let mut runs = vec![
            run("push_home", "rf3", 0, 1.0),
            run("push_home", "rf3", 1, 1.0),
            run("push_home", "rf1", 0, 0.0),
            run("collect", "rf2", 0, 3.0),
        ];
        runs[0].per_episode = episodes.clone();
        runs[1].per_episode = vec![1.0; 25];
        runs[2].per_episode = vec![0.0; 50];
        let s = summarise(&runs, 0).unwrap();
        let cell = |task: &str, reward: &str| {
            s.secondary
                .iter()
                .find(|c| c.task == task && c.reward == reward)
                .unwrap()
        };
        assert_eq!(
            cell("push_home", "rf3").episodes_to_success_rate,
            Some((2, Some(28.0)))
        );
        assert_eq!(cell("push_home", "rf1").episodes_to_success_rate, Some((0, None)));
        assert_eq!(cell("collect", "rf2").episodes_to_success_rate, None);
        let md = summary_markdown(&s);
        assert!(md.contains("| rf3 | 2 | 0.00 | 28 (2/2) |\n"), "{md}");
        assert!(md.contains("| rf1 | 1 | 0.00 | - (0/1) |\n"), "{md}");
        assert!(md.contains("| rf2 | 1 | 0.00 |\n"), "{md}");
    }
}
