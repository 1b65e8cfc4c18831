//! Seed 002's tables that are not the grid's own summary, computed from grids' outputs:
//! `robobo-lab repro seed002 --from runs/paper [--from runs/side_lr1e-3 ...]`.
//!
//! For every cell of every grid given: the training curves (median over seeds of the best 10-episode
//! mean, of the standard deviation over the last 100 training episodes, and of the mean of the last
//! 100), the training loss (median over seeds of the mean Huber loss over the 10 episodes up to episode
//! 50, 100 and 200), and the final greedy task metric of every seed. The numbers come only from the
//! runs' `result.json` and `episodes.csv`; nothing is trained.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::error::ReproError;
use robobo_report::median;
use robobo_runner::files::write_atomic;
use robobo_runner::{RunResult, collect_results};

/// `robobo-lab repro seed002`.
#[derive(Debug, Clone, clap::Args)]
pub struct Seed002Args {
    /// A grid's output directory (its `--out`); repeat for several (the paper grid and its side runs).
    #[arg(long = "from", required = true)]
    pub from: Vec<PathBuf>,
    /// Where `seed002.md`, `curves.csv`, `losses.csv` and `finals.csv` go; default: the first `--from`.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// The width of the peak's moving window (episodes).
pub const PEAK_WINDOW: usize = 10;
/// How many final training episodes the oscillation and the last mean cover.
pub const LAST_EPISODES: usize = 100;
/// The episodes (1-based) at which the loss is read, each as the mean over the [`PEAK_WINDOW`] episodes
/// up to it.
pub const LOSS_EPISODES: [usize; 3] = [50, 100, 200];

/// One run's training curve, summarised.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CurveStats {
    /// The best mean over [`PEAK_WINDOW`] consecutive episodes.
    pub peak: f64,
    /// The sample standard deviation over the last [`LAST_EPISODES`] episodes.
    pub oscillation: f64,
    /// The mean over the last [`LAST_EPISODES`] episodes.
    pub last_mean: f64,
}

/// Summarises a per-episode task metric; `None` with fewer than [`PEAK_WINDOW`] episodes (or fewer than
/// two, for the deviation).
pub fn curve_stats(per_episode: &[f64]) -> Option<CurveStats> {
    if per_episode.len() < PEAK_WINDOW.max(2) {
        return None;
    }
    let peak = per_episode
        .windows(PEAK_WINDOW)
        .map(|w| w.iter().sum::<f64>() / PEAK_WINDOW as f64)
        .fold(f64::NEG_INFINITY, f64::max);
    let last = &per_episode[per_episode.len().saturating_sub(LAST_EPISODES)..];
    Some(CurveStats {
        peak,
        oscillation: super::stats::variance(last).sqrt(),
        last_mean: super::stats::mean(last),
    })
}

/// The mean of the finite losses of episodes `episode + 1 - PEAK_WINDOW ..= episode` (1-based); `None`
/// when the run is shorter or no update happened in the window (NaN losses).
pub fn loss_near(losses: &[f64], episode: usize) -> Option<f64> {
    if episode < PEAK_WINDOW || losses.len() < episode {
        return None;
    }
    let finite: Vec<f64> = losses[episode - PEAK_WINDOW..episode]
        .iter()
        .copied()
        .filter(|l| l.is_finite())
        .collect();
    (!finite.is_empty()).then(|| super::stats::mean(&finite))
}

/// A row of `curves.csv`: medians over the cell's seeds.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CurveRow {
    /// The grid (its output directory's name).
    pub grid: String,
    /// The task.
    pub task: String,
    /// The reward variant.
    pub reward: String,
    /// Seeds with a curve long enough to summarise.
    pub seeds: usize,
    /// Median over seeds of the best 10-episode mean.
    pub peak: f64,
    /// Median over seeds of the standard deviation over the last 100 episodes.
    pub oscillation: f64,
    /// Median over seeds of the mean of the last 100 episodes.
    pub last_100: f64,
}

/// A row of `losses.csv`: medians over the cell's seeds (empty where no seed had the episode).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LossRow {
    /// The grid.
    pub grid: String,
    /// The task.
    pub task: String,
    /// The reward variant.
    pub reward: String,
    /// Seeds.
    pub seeds: usize,
    /// Median over seeds of the mean loss over episodes 41-50.
    pub loss_50: Option<f64>,
    /// Median over seeds of the mean loss over episodes 91-100.
    pub loss_100: Option<f64>,
    /// Median over seeds of the mean loss over episodes 191-200.
    pub loss_200: Option<f64>,
    /// Median over seeds of the mean max-Q (the `max_q` column: the online network's mean max-Q over
    /// the run's probe set) over episodes 41-50; `None` for grids whose `episodes.csv` has no `max_q` column.
    pub max_q_50: Option<f64>,
    /// The same over episodes 91-100.
    pub max_q_100: Option<f64>,
    /// The same over episodes 191-200.
    pub max_q_200: Option<f64>,
}

/// A row of `finals.csv`: the final greedy task metric of every seed.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FinalRow {
    /// The grid.
    pub grid: String,
    /// The task.
    pub task: String,
    /// The reward variant.
    pub reward: String,
    /// The metric's name.
    pub metric: String,
    /// The mean over seeds.
    pub mean: f64,
    /// Every seed's value, ascending, space-separated.
    pub values: String,
}

/// Everything the command computes.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Seed002Tables {
    /// Training curves per cell.
    pub curves: Vec<CurveRow>,
    /// Training losses per cell.
    pub losses: Vec<LossRow>,
    /// Final greedy metrics per cell.
    pub finals: Vec<FinalRow>,
}

/// Reads every finished run of the grids in `from` and computes the tables.
pub fn tables(from: &[PathBuf]) -> Result<Seed002Tables, ReproError> {
    let mut tables = Seed002Tables::default();
    for dir in from {
        let grid = dir
            .file_name()
            .map_or_else(|| dir.display().to_string(), |n| n.to_string_lossy().into_owned());
        let results = collect_results(std::slice::from_ref(dir)).map_err(grid_error)?;
        if results.is_empty() {
            return Err(ReproError::Options(format!(
                "{}: no finished run (no runs/*/result.json)",
                dir.display()
            )));
        }
        let mut cells: Vec<(String, String)> = results
            .iter()
            .map(|r| (r.task.clone(), r.reward.clone()))
            .collect();
        cells.dedup();
        cells.sort();
        cells.dedup();
        for (task, reward) in cells {
            let runs: Vec<&RunResult> = results
                .iter()
                .filter(|r| r.task == task && r.reward == reward)
                .collect();
            let stats: Vec<CurveStats> = runs
                .iter()
                .filter_map(|r| curve_stats(&r.training_metric))
                .collect();
            let med = |f: fn(&CurveStats) -> f64| median_of(stats.iter().map(f).collect());
            if !stats.is_empty() {
                tables.curves.push(CurveRow {
                    grid: grid.clone(),
                    task: task.clone(),
                    reward: reward.clone(),
                    seeds: stats.len(),
                    peak: med(|s| s.peak),
                    oscillation: med(|s| s.oscillation),
                    last_100: med(|s| s.last_mean),
                });
            }
            let (mut losses, mut max_q) = (Vec::new(), Vec::new());
            for run in &runs {
                let (l, q) = read_losses(&dir.join("runs").join(&run.id))?;
                losses.push(l);
                max_q.push(q);
            }
            let median_near = |series: &[Vec<f64>], episode: usize| {
                let near: Vec<f64> = series.iter().filter_map(|l| loss_near(l, episode)).collect();
                (!near.is_empty()).then(|| median_of(near))
            };
            let at = |episode: usize| median_near(&losses, episode);
            let q_at = |episode: usize| median_near(&max_q, episode);
            tables.losses.push(LossRow {
                grid: grid.clone(),
                task: task.clone(),
                reward: reward.clone(),
                seeds: runs.len(),
                loss_50: at(LOSS_EPISODES[0]),
                loss_100: at(LOSS_EPISODES[1]),
                loss_200: at(LOSS_EPISODES[2]),
                max_q_50: q_at(LOSS_EPISODES[0]),
                max_q_100: q_at(LOSS_EPISODES[1]),
                max_q_200: q_at(LOSS_EPISODES[2]),
            });
            let mut values: Vec<f64> = runs.iter().map(|r| r.final_metric).collect();
            values.sort_by(f64::total_cmp);
            tables.finals.push(FinalRow {
                grid: grid.clone(),
                task,
                reward,
                metric: runs[0].metric.clone(),
                mean: super::stats::mean(&values),
                values: values
                    .iter()
                    .map(|v| format!("{v:.2}"))
                    .collect::<Vec<_>>()
                    .join(" "),
            });
        }
    }
    Ok(tables)
}

fn grid_error(e: robobo_runner::Error) -> ReproError {
    ReproError::Options(e.to_string())
}

fn median_of(mut values: Vec<f64>) -> f64 {
    values.sort_by(f64::total_cmp);
    median(&values).unwrap_or(f64::NAN)
}

/// The `mean_loss` and `max_q` columns of a run's `episodes.csv`, one value per episode (NaN where no
/// update happened, or where the grid did not measure max-Q).
fn read_losses(run_dir: &Path) -> Result<(Vec<f64>, Vec<f64>), ReproError> {
    let rows = robobo_runner::read_episodes(run_dir)?;
    Ok((
        rows.iter().map(|r| r.mean_loss).collect(),
        rows.iter().map(|r| r.max_q.unwrap_or(f64::NAN)).collect(),
    ))
}

fn csv_bytes<T: Serialize>(rows: &[T]) -> Result<Vec<u8>, ReproError> {
    robobo_runner::files::csv_bytes(rows).map_err(|e| ReproError::Options(format!("CSV: {e}")))
}

fn cell(value: Option<f64>) -> String {
    value.map_or_else(|| "-".into(), |v| format!("{v:.2}"))
}

/// The tables as Markdown, as REPRODUCTION.md shows them.
pub fn markdown(tables: &Seed002Tables) -> String {
    let mut md = String::from("# Seed 002: training curves, losses and final policies\n\n");
    md.push_str(
        "Training curves (the per-episode task metric), median over seeds of: the best 10-episode mean \
         (peak), the standard deviation over the last 100 training episodes (oscillation), and the mean of \
         the last 100.\n\n",
    );
    crate::error::table_head(
        &mut md,
        "grid | task | reward | seeds | peak | oscillation | last 100",
    );
    for r in &tables.curves {
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {:.2} | {:.2} | {:.2} |",
            r.grid, r.task, r.reward, r.seeds, r.peak, r.oscillation, r.last_100
        );
    }
    md.push_str(
        "\nTraining loss (Huber) and Q-value scale (max-Q: the online network's mean max-Q over the run's \
         probe set; `-` for grids without the column), median over seeds of the mean over the 10 episodes \
         up to episode 50, 100 and 200:\n\n",
    );
    crate::error::table_head(
        &mut md,
        "grid | task | reward | seeds | loss @50 | loss @100 | loss @200 | max-Q @50 | max-Q @100 | max-Q @200",
    );
    for r in &tables.losses {
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            r.grid,
            r.task,
            r.reward,
            r.seeds,
            cell(r.loss_50),
            cell(r.loss_100),
            cell(r.loss_200),
            cell(r.max_q_50),
            cell(r.max_q_100),
            cell(r.max_q_200)
        );
    }
    md.push_str("\nFinal greedy task metric of every seed, ascending:\n\n");
    crate::error::table_head(&mut md, "grid | task | reward | metric | mean | every seed");
    for r in &tables.finals {
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {:.2} | {} |",
            r.grid, r.task, r.reward, r.metric, r.mean, r.values
        );
    }
    md
}

/// Runs the command: computes the tables, writes them (atomically) and returns the files written.
pub fn run_cli(args: &Seed002Args) -> Result<Vec<PathBuf>, ReproError> {
    let tables = tables(&args.from)?;
    let out = args.out.clone().unwrap_or_else(|| args.from[0].clone());
    std::fs::create_dir_all(&out).map_err(|cause| ReproError::Io {
        path: out.clone(),
        cause,
    })?;
    let files = [
        ("seed002.md", markdown(&tables).into_bytes()),
        ("curves.csv", csv_bytes(&tables.curves)?),
        ("losses.csv", csv_bytes(&tables.losses)?),
        ("finals.csv", csv_bytes(&tables.finals)?),
    ];
    let mut written = Vec::new();
    for (name, bytes) in files {
        let path = out.join(name);
        write_atomic(&path, &bytes)?;
        written.push(path);
    }
    Ok(written)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn curve_stats_on_a_hand_computed_series() {
        // 0..120: the best 10-episode mean is that of 110..=119, 114.5; the last 100 are 20..=119, mean
        // 69.5, sample variance 100 * 101 / 12 = 841.67, deviation 29.011.
        let series: Vec<f64> = (0..120).map(f64::from).collect();
        let stats = curve_stats(&series).unwrap();
        assert_eq!(stats.peak, 114.5);
        assert_eq!(stats.last_mean, 69.5);
        assert!((stats.oscillation - (100.0f64 * 101.0 / 12.0).sqrt()).abs() < 1e-9);
        // A peak in the middle: ten 5s between zeros.
        let mut spike = vec![0.0; 50];
        spike[20..30].fill(5.0);
        let stats = curve_stats(&spike).unwrap();
        assert_eq!(stats.peak, 5.0);
        assert_eq!(stats.last_mean, 1.0); // 50 values, ten of them 5
        assert!(curve_stats(&[1.0; 9]).is_none());
    }

    #[test]
    fn the_loss_near_an_episode_skips_episodes_without_updates() {
        let mut losses = vec![f64::NAN; 5];
        losses.extend((1..=195).map(f64::from));
        // Episodes 41..=50 are indices 40..=49, losses 36..=45: mean 40.5.
        assert_eq!(loss_near(&losses, 50), Some(40.5));
        // Episodes 1..=10: five NaN and 1..=5.
        assert_eq!(loss_near(&losses, 10), Some(3.0));
        assert_eq!(loss_near(&losses, 200), Some(190.5));
        assert_eq!(loss_near(&losses, 201), None);
        assert_eq!(loss_near(&[f64::NAN; 20], 10), None);
    }
}
