//! Seed 001: touching the object, with any part or with the front only, learned by a DQN.
//!
//! The study is grids plus a report step. Per touch task, the preset `scenarios/grids/seed001/<task>.ron`
//! (`<task>_pixels.ron` with `--pixels`) crosses the task with seed 001's two machines for it (with and
//! without the stagnation penalty); `repro seed001` runs each through the grid's runner (the same runs,
//! pool, resume and files as `robobo-lab grid`, into `--out/<task>/`) after setting seeds, episodes and
//! agent from its flags. The report step then reads every run's task metric per training episode
//! (success, which no reward decides) and its greedy evaluation: accuracy is the success rate over the
//! last 100 episodes, as the seed's; a run reaches its goal at the first episode N >= 100 whose last
//! 100 episodes reach the target (90% for touch_any, 80% for touch_front, the seed's).
//!
//! Outputs under `--out`: the grids (`<task>/`, each with its own `report.html`), and the study's
//! `episodes.csv` (every episode of every run), `summary.csv`, `seed001.md` (the table beside the seed's
//! figures) and `accuracy.png` (accuracy against episodes, the mean over seeds per cell).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use plotters::prelude::*;

use crate::outputs::Outputs;
use robobo_compose::{Kind, Scenarios};
use robobo_report::{FONT_FAMILY, PlotArea, draw_legend, render_png};
use robobo_runner::{
    self as grid, CodeVersion, GridOptions, Preset, RunResult, Shard, read_episodes, run_dir,
};
use robobo_runner::{Error, Result};

/// The accuracy window (episodes), the seed's "minimum of 100 runs".
pub const WINDOW: usize = 100;

/// Greedy evaluation episodes after training, on worlds seeded `EVAL_SEED_BASE + k`, the same for
/// every run.
pub const EVAL_EPISODES: u64 = 100;

/// One cell of the study: a task, a reward machine and the accuracy to reach.
#[derive(Debug, Clone, PartialEq)]
pub struct Cell {
    /// The task file's stem under `tasks/`.
    pub task: String,
    /// The machine file's stem under `rewards/seed001/`.
    pub reward: String,
    /// The accuracy to reach (0..1).
    pub target: f64,
}

/// The study's settings; `Default` is what `robobo-lab repro seed001` runs.
#[derive(Debug, Clone, PartialEq)]
pub struct Seed001Options {
    /// Seeds per cell. Default 10.
    pub seeds: u64,
    /// Training episodes per run. Default 600.
    pub episodes: usize,
    /// Worker threads (one run each). Default 2.
    pub jobs: usize,
    /// Delete the results of an earlier study in `out` and start over; otherwise finished runs of the
    /// same configuration are kept (as `grid --resume`) and another configuration is an error.
    pub overwrite: bool,
    /// The agent settings file, relative to the scenarios root. Default `agents/seed001.ron`.
    pub agent: PathBuf,
    /// The scenarios root. Default `scenarios`.
    pub scenarios: PathBuf,
    /// The output directory. Default `runs/seed001`.
    pub out: PathBuf,
    /// The cells. Default: touch_any and touch_front, each with its machine with and without the
    /// stagnation penalty.
    pub cells: Vec<Cell>,
    /// Learn from pixels: the tasks' `_pixels` files (4 stacked 64 x 64 grayscale frames) and the
    /// convolutional agent, whose settings `agent` then names (with `conv_layers`). Default false: the
    /// feature MLP.
    pub pixels: bool,
    /// The code that runs the study, recorded in each grid's `slice.json`. Default: this library's
    /// version with no commit ([`CodeVersion::of_runner`]).
    pub code: CodeVersion,
}

impl Default for Seed001Options {
    fn default() -> Self {
        let cell = |task: &str, reward: &str, target| Cell {
            task: task.into(),
            reward: reward.into(),
            target,
        };
        Seed001Options {
            seeds: 10,
            episodes: 600,
            jobs: 2,
            overwrite: false,
            agent: PathBuf::from("agents/seed001.ron"),
            scenarios: PathBuf::from("scenarios"),
            out: PathBuf::from("runs/seed001"),
            cells: vec![
                cell("touch_any", "touch_any_no_stagnation", 0.9),
                cell("touch_any", "touch_any", 0.9),
                cell("touch_front", "touch_front_no_stagnation", 0.8),
                cell("touch_front", "touch_front", 0.8),
            ],
            pixels: false,
            code: CodeVersion::of_runner(),
        }
    }
}

/// One training run's record.
#[derive(Debug, Clone, PartialEq)]
pub struct RunRecord {
    /// The cell's index in the options.
    pub cell: usize,
    /// The run's seed.
    pub seed: u64,
    /// Per episode: success, return, steps.
    pub episodes: Vec<EpisodeRecord>,
    /// The first episode (1-based) whose last [`WINDOW`] episodes reach the cell's target.
    pub reached: Option<usize>,
    /// After training, the greedy policy's success rate on the [`EVAL_EPISODES`] evaluation worlds.
    pub greedy_success: f64,
    /// Wall time of the run (s).
    pub seconds: f64,
}

/// One training episode.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EpisodeRecord {
    /// Whether the task succeeded.
    pub success: bool,
    /// The shaped return.
    pub episode_return: f64,
    /// Steps taken.
    pub steps: u64,
}

/// A cell's figures over its seeds.
#[derive(Debug, Clone, PartialEq)]
pub struct CellSummary {
    /// The cell.
    pub cell: Cell,
    /// Runs.
    pub runs: usize,
    /// Runs that reached the target within the episodes.
    pub reached: usize,
    /// Median episodes to the target over the runs that reached it.
    pub median_episodes: Option<f64>,
    /// Fewest and most episodes to the target over those runs.
    pub range: Option<(usize, usize)>,
    /// Mean accuracy over the last [`WINDOW`] episodes at the end of training.
    pub final_accuracy: f64,
    /// Mean greedy success rate on the evaluation worlds after training.
    pub greedy_success: f64,
}

/// Everything the study measured.
#[derive(Debug, Clone, PartialEq)]
pub struct Seed001Report {
    /// Every run, in cell then seed order.
    pub runs: Vec<RunRecord>,
    /// Per cell.
    pub cells: Vec<CellSummary>,
    /// The files written.
    pub files: Vec<PathBuf>,
    /// Wall time of the whole study (s).
    pub seconds: f64,
}

/// The first episode `n` (1-based, `n >= window`) whose last `window` successes reach `target`.
pub fn episodes_to_reach(successes: &[bool], window: usize, target: f64) -> Option<usize> {
    if window == 0 || successes.len() < window {
        return None;
    }
    let mut count = successes[..window].iter().filter(|&&s| s).count();
    // Compare counts, not ratios, so 90 of 100 is exactly 90%.
    let needed = (target * window as f64 - 1e-9).ceil() as usize;
    if count >= needed {
        return Some(window);
    }
    for n in window..successes.len() {
        count += usize::from(successes[n]);
        count -= usize::from(successes[n - window]);
        if count >= needed {
            return Some(n + 1);
        }
    }
    None
}

/// The accuracy after each episode: the success rate over the last `window` episodes (over all of them
/// while fewer than `window` have run).
pub fn rolling_accuracy(successes: &[bool], window: usize) -> Vec<f64> {
    let mut out = Vec::with_capacity(successes.len());
    let mut count = 0usize;
    for (i, &s) in successes.iter().enumerate() {
        count += usize::from(s);
        if i >= window {
            count -= usize::from(successes[i - window]);
        }
        out.push(count as f64 / (i + 1).min(window.max(1)) as f64);
    }
    out
}

fn bad(message: String) -> Error {
    Error::Invalid(format!("repro seed001: {message}"))
}

/// The study's preset for `task` (`seed001/<task>[_pixels]`), with the options' seeds, episodes and agent,
/// and only the options' machines for that task.
fn preset_for(options: &Seed001Options, scenarios: &Scenarios, task: &str) -> Result<Preset> {
    let suffix = if options.pixels { "_pixels" } else { "" };
    let path = scenarios.resolve(Kind::Grid, &format!("seed001/{task}{suffix}"))?;
    let mut preset = Preset::load(&path)?;
    let rewards: Vec<&str> = (options.cells.iter())
        .filter(|c| c.task == task)
        .map(|c| c.reward.as_str())
        .collect();
    preset
        .file
        .rewards
        .retain(|r| rewards.contains(&r.label().as_str()));
    if let Some(missing) = rewards
        .iter()
        .find(|r| !preset.file.rewards.iter().any(|v| v.label() == **r))
    {
        return Err(bad(format!(
            "{}: has no reward machine {missing:?}",
            path.display()
        )));
    }
    let episodes = u32::try_from(options.episodes)
        .ok()
        .filter(|&e| e <= grid::MAX_EPISODES)
        .ok_or_else(|| {
            bad(format!(
                "--episodes must be at most {} (got {})",
                grid::MAX_EPISODES,
                options.episodes
            ))
        })?;
    preset.file.seeds = options.seeds;
    preset.file.first_seed = 0;
    preset.file.episodes = preset.file.tasks.iter().map(|t| (t.clone(), episodes)).collect();
    preset.file.eval_episodes = EVAL_EPISODES as u32;
    preset.file.agent = options.scenarios.join(&options.agent).display().to_string();
    Ok(preset)
}

/// A finished grid run as the study counts it: success per training episode (primary metric > 0.5),
/// return and steps from its `episodes.csv`, greedy success over its evaluation episodes.
fn record_of(cell: usize, target: f64, result: &RunResult, dir: &Path) -> Result<RunRecord> {
    let rows = read_episodes(dir)?;
    let episodes: Vec<EpisodeRecord> = rows
        .iter()
        .map(|r| EpisodeRecord {
            success: r.task_metric > 0.5,
            episode_return: r.shaped_return,
            steps: u64::from(r.steps),
        })
        .collect();
    let successes: Vec<bool> = episodes.iter().map(|e| e.success).collect();
    let wins = result.eval_metric.iter().filter(|&&m| m > 0.5).count();
    Ok(RunRecord {
        cell,
        seed: result.seed,
        reached: episodes_to_reach(&successes, WINDOW, target),
        greedy_success: wins as f64 / result.eval_metric.len().max(1) as f64,
        episodes,
        seconds: result.wall_s,
    })
}

/// Runs the whole study and writes its files into `options.out`.
pub fn run_seed001(options: &Seed001Options) -> Result<Seed001Report> {
    if options.seeds == 0 || options.cells.is_empty() {
        return Err(bad("at least one seed and one cell".into()));
    }
    if options.seeds > grid::MAX_SEEDS {
        return Err(bad(format!(
            "--seeds must be at most {} (got {})",
            grid::MAX_SEEDS,
            options.seeds
        )));
    }
    if options.episodes < WINDOW {
        return Err(bad(format!(
            "--episodes must be at least the accuracy window, {WINDOW} (got {})",
            options.episodes
        )));
    }
    let started = std::time::Instant::now();
    let scenarios = Scenarios::new(&options.scenarios);
    let mut tasks: Vec<&str> = Vec::new();
    for cell in &options.cells {
        if !tasks.contains(&cell.task.as_str()) {
            tasks.push(&cell.task);
        }
    }
    // Every grid is validated (every file loaded, every machine bound) before the first run starts.
    let grids = tasks
        .iter()
        .map(|task| grid::validate(preset_for(options, &scenarios, task)?, &scenarios))
        .collect::<Result<Vec<_>>>()?;
    let mut runs = Vec::new();
    for (task, validated) in tasks.iter().zip(&grids) {
        let grid_options = GridOptions {
            out: options.out.join(task),
            shard: Shard::WHOLE,
            resume: !options.overwrite,
            overwrite: options.overwrite,
            jobs: options.jobs,
            code: options.code.clone(),
        };
        let outcome = robobo_runner::run_grid_with_progress(validated, &grid_options)?;
        for result in &outcome.results {
            let Some(cell) =
                (options.cells.iter()).position(|c| c.task == *task && c.reward == result.reward)
            else {
                continue;
            };
            let dir = run_dir(&grid_options.out, &result.id);
            runs.push(record_of(cell, options.cells[cell].target, result, &dir)?);
        }
    }
    runs.sort_by_key(|r| (r.cell, r.seed));
    let cells = (0..options.cells.len())
        .map(|c| summarise(&options.cells[c], c, &runs))
        .collect();
    let mut report = Seed001Report {
        runs,
        cells,
        files: Vec::new(),
        seconds: 0.0,
    };
    report.seconds = started.elapsed().as_secs_f64();
    report.files = write_outputs(options, &report)?;
    Ok(report)
}

fn summarise(cell: &Cell, index: usize, runs: &[RunRecord]) -> CellSummary {
    let mine: Vec<&RunRecord> = runs.iter().filter(|r| r.cell == index).collect();
    let mut reached: Vec<usize> = mine.iter().filter_map(|r| r.reached).collect();
    reached.sort_unstable();
    let median_episodes = (!reached.is_empty()).then(|| {
        let n = reached.len();
        if n % 2 == 1 {
            reached[n / 2] as f64
        } else {
            (reached[n / 2 - 1] + reached[n / 2]) as f64 / 2.0
        }
    });
    let final_accuracy = mine
        .iter()
        .map(|r| {
            let tail = &r.episodes[r.episodes.len().saturating_sub(WINDOW)..];
            tail.iter().filter(|e| e.success).count() as f64 / tail.len().max(1) as f64
        })
        .sum::<f64>()
        / mine.len().max(1) as f64;
    let greedy_success = mine.iter().map(|r| r.greedy_success).sum::<f64>() / mine.len().max(1) as f64;
    CellSummary {
        greedy_success,
        cell: cell.clone(),
        runs: mine.len(),
        reached: reached.len(),
        median_episodes,
        range: reached.first().zip(reached.last()).map(|(&a, &b)| (a, b)),
        final_accuracy,
    }
}

/// The seed's figure for a cell: (episodes, accuracy, with or without the stagnation penalty).
fn seed_figure(cell: &Cell) -> &'static str {
    match (cell.task.as_str(), cell.reward.ends_with("_no_stagnation")) {
        ("touch_any", true) => "812 (any part, 90%, no stagnation penalty)",
        ("touch_front", false) => "123 (gripper, 80%, stagnation penalty)",
        _ => "-",
    }
}

/// A row of `episodes.csv`: one training episode of one run.
#[derive(serde::Serialize)]
struct EpisodeCsvRow<'a> {
    task: &'a str,
    reward: &'a str,
    seed: u64,
    episode: usize,
    success: u8,
    #[serde(rename = "return")]
    episode_return: f64,
    steps: u64,
    accuracy: f64,
}

/// A row of `summary.csv`: one cell over its seeds (empty episode fields when no run reached the target).
#[derive(serde::Serialize)]
struct SummaryCsvRow<'a> {
    task: &'a str,
    reward: &'a str,
    target: f64,
    runs: usize,
    reached: usize,
    median_episodes: Option<f64>,
    min_episodes: Option<usize>,
    max_episodes: Option<usize>,
    final_accuracy: f64,
    greedy_success: f64,
}

fn write_outputs(options: &Seed001Options, report: &Seed001Report) -> Result<Vec<PathBuf>> {
    let mut files = Outputs::new(&options.out)?;
    // Both tables through the csv crate from row structs, so a header always names its columns.
    let mut episodes = Vec::new();
    for run in &report.runs {
        let cell = &options.cells[run.cell];
        let successes: Vec<bool> = run.episodes.iter().map(|e| e.success).collect();
        let accuracy = rolling_accuracy(&successes, WINDOW);
        for (i, e) in run.episodes.iter().enumerate() {
            episodes.push(EpisodeCsvRow {
                task: &cell.task,
                reward: &cell.reward,
                seed: run.seed,
                episode: i + 1,
                success: u8::from(e.success),
                episode_return: e.episode_return,
                steps: e.steps,
                accuracy: accuracy[i],
            });
        }
    }
    files.csv("episodes.csv", &episodes)?;
    let summary: Vec<SummaryCsvRow> = report
        .cells
        .iter()
        .map(|c| SummaryCsvRow {
            task: &c.cell.task,
            reward: &c.cell.reward,
            target: c.cell.target,
            runs: c.runs,
            reached: c.reached,
            median_episodes: c.median_episodes,
            min_episodes: c.range.map(|r| r.0),
            max_episodes: c.range.map(|r| r.1),
            final_accuracy: c.final_accuracy,
            greedy_success: c.greedy_success,
        })
        .collect();
    files.csv("summary.csv", &summary)?;
    files.write("seed001.md", markdown(options, report).as_bytes())?;
    plot_accuracy(&files.add("accuracy.png"), options, report)?;
    Ok(files.into_files())
}

/// The Markdown table, beside the seed's figures.
pub fn markdown(options: &Seed001Options, report: &Seed001Report) -> String {
    let mut md = String::from("# Seed 001: touching the object\n\n");
    let _ = writeln!(
        md,
        "{}: {} seeds per cell, {} training episodes per run, agent `{}`; accuracy = successes in the last {WINDOW} episodes. {:.0} s wall time on {} threads.\n",
        if options.pixels {
            "Pixels (4 stacked 64 x 64 grayscale frames), convolutional Q-network"
        } else {
            "Features (IR, wheels, red per third, red in the bottom third), MLP 2 x 128"
        },
        options.seeds,
        options.episodes,
        options.agent.display(),
        report.seconds,
        options.jobs
    );
    md.push_str("| task | reward | target | runs reaching it | median episodes to target | range | final accuracy | greedy success | seed |\n");
    md.push_str("| --- | --- | --- | --- | --- | --- | --- | --- | --- |\n");
    for c in &report.cells {
        let _ = writeln!(
            md,
            "| {} | {} | {:.0}% | {}/{} | {} | {} | {:.1}% | {:.1}% | {} |",
            c.cell.task,
            c.cell.reward,
            c.cell.target * 100.0,
            c.reached,
            c.runs,
            c.median_episodes
                .map_or("not reached".into(), |m| format!("{m:.0}")),
            c.range.map_or("-".into(), |(a, b)| format!("{a}-{b}")),
            c.final_accuracy * 100.0,
            c.greedy_success * 100.0,
            seed_figure(&c.cell)
        );
    }
    md.push_str(
        "\nThe median is over the runs that reached the target; runs that did not are counted in the \
         \"runs reaching it\" column. Final accuracy: the last 100 training episodes (exploring); greedy \
         success: the trained policy on 100 evaluation worlds, the same for every run. Plot: `accuracy.png`.\n",
    );
    md
}

const COLOURS: [RGBColor; 4] = [
    RGBColor(214, 39, 40),
    RGBColor(31, 119, 180),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
];

fn plot_accuracy(path: &Path, options: &Seed001Options, report: &Seed001Report) -> Result<()> {
    let (width, height) = (1000u32, 600u32);
    let episodes = options.episodes;
    // The mean over seeds of each cell's rolling accuracy.
    let curves: Vec<Vec<(f64, f64)>> = (0..options.cells.len())
        .map(|c| {
            let runs: Vec<Vec<f64>> = report
                .runs
                .iter()
                .filter(|r| r.cell == c)
                .map(|r| rolling_accuracy(&r.episodes.iter().map(|e| e.success).collect::<Vec<_>>(), WINDOW))
                .collect();
            (0..episodes)
                .map(|i| {
                    let mean = runs.iter().map(|a| a[i]).sum::<f64>() / runs.len().max(1) as f64;
                    ((i + 1) as f64, mean * 100.0)
                })
                .collect()
        })
        .collect();
    Ok(render_png(path, (width, height), |root: &PlotArea<'_>| {
        root.fill(&WHITE)?;
        let mut chart = ChartBuilder::on(root)
            .caption(
                format!(
                    "Seed 001: accuracy over the last {WINDOW} episodes (mean of {} seeds)",
                    options.seeds
                ),
                (FONT_FAMILY, 24),
            )
            .margin(16)
            .margin_right(32)
            .x_label_area_size(52)
            .y_label_area_size(64)
            .build_cartesian_2d(0.0..episodes as f64, 0.0..100.0)?;
        chart
            .configure_mesh()
            .x_desc("training episode")
            .y_desc("accuracy (%)")
            .x_label_formatter(&|x: &f64| format!("{}", x.round() as i64))
            .y_label_formatter(&|y: &f64| format!("{}", y.round() as i64))
            .axis_desc_style((FONT_FAMILY, 18))
            .label_style((FONT_FAMILY, 15))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()?;
        for (c, cell) in options.cells.iter().enumerate() {
            let colour = COLOURS[c % COLOURS.len()];
            chart
                .draw_series(LineSeries::new(curves[c].iter().copied(), colour.stroke_width(2)))?
                .label(format!("{} / {}", cell.task, cell.reward))
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2)));
            let target = cell.target * 100.0;
            chart.draw_series(LineSeries::new(
                [(0.0, target), (episodes as f64, target)],
                colour.mix(0.35).stroke_width(1),
            ))?;
        }
        draw_legend(&mut chart, SeriesLabelPosition::LowerRight)
    })?)
}

/// `robobo-lab repro seed001` options.
#[derive(Debug, clap::Args)]
pub struct Seed001Args {
    /// Seeds per cell.
    #[arg(long, default_value_t = 10)]
    pub seeds: u64,
    /// Training episodes per run.
    #[arg(long, default_value_t = 600)]
    pub episodes: usize,
    /// Worker threads, one run each.
    #[arg(long, default_value_t = 2)]
    pub jobs: usize,
    /// The agent settings, relative to `--scenarios` (default `agents/seed001.ron`, with `--pixels`
    /// `agents/seed001/cnn.ron`).
    #[arg(long)]
    pub agent: Option<PathBuf>,
    /// Learn from pixels with the convolutional Q-network (the tasks' `_pixels` files).
    #[arg(long)]
    pub pixels: bool,
    /// The output directory (default `runs/seed001`, with `--pixels` `runs/seed001_pixels`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Only the cells of this task (`touch_any` or `touch_front`).
    #[arg(long)]
    pub task: Option<String>,
    /// Where `tasks/touch_*.ron`, `rewards/seed001/*.ron` and `grids/seed001/*.ron` are.
    #[arg(long, default_value = "scenarios")]
    pub scenarios: PathBuf,
    /// Delete an earlier study's results in `--out` and start over (by default finished runs of the
    /// same configuration are kept, so an interrupted study continues where it stopped).
    #[arg(long)]
    pub overwrite: bool,
}

/// Runs the study `args` asks for with `code` recorded as the code that ran it, and prints its table.
pub fn run_cli(args: &Seed001Args, code: &CodeVersion) -> Result<()> {
    let options = Seed001Options {
        code: code.clone(),
        seeds: args.seeds,
        episodes: args.episodes,
        jobs: args.jobs,
        overwrite: args.overwrite,
        agent: args.agent.clone().unwrap_or_else(|| {
            PathBuf::from(if args.pixels {
                "agents/seed001/cnn.ron"
            } else {
                "agents/seed001.ron"
            })
        }),
        pixels: args.pixels,
        out: args.out.clone().unwrap_or_else(|| {
            PathBuf::from(if args.pixels {
                "runs/seed001_pixels"
            } else {
                "runs/seed001"
            })
        }),
        scenarios: args.scenarios.clone(),
        ..Seed001Options::default()
    };
    let mut options = options;
    if let Some(task) = &args.task {
        options.cells.retain(|c| &c.task == task);
        if options.cells.is_empty() {
            return Err(bad(format!(
                "--task {task}: no such cell (touch_any, touch_front)"
            )));
        }
    }
    let report = run_seed001(&options)?;
    for c in &report.cells {
        println!(
            "{:<12} {:<26} reached {:.0}%: {}/{} runs, median {} episodes; final accuracy {:.1}%, greedy {:.1}%",
            c.cell.task,
            c.cell.reward,
            c.cell.target * 100.0,
            c.reached,
            c.runs,
            c.median_episodes.map_or("-".into(), |m| format!("{m:.0}")),
            c.final_accuracy * 100.0,
            c.greedy_success * 100.0
        );
    }
    println!(
        "{:.0} s; report: {}",
        report.seconds,
        options.out.join("seed001.md").display()
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_goal_is_reached_at_the_first_window_at_the_target() {
        // 89 successes in the first 100: not yet; the 101st succeeds and the 1st (a failure) leaves:
        // 90 of the last 100 at episode 101.
        let mut s = vec![false; 11];
        s.extend(vec![true; 89]);
        s.push(true);
        assert_eq!(episodes_to_reach(&s, 100, 0.9), Some(101));
        assert_eq!(episodes_to_reach(&s[..100], 100, 0.9), None);
        assert_eq!(episodes_to_reach(&s[..100], 100, 0.89), Some(100));
        assert_eq!(
            episodes_to_reach(&s[..50], 100, 0.1),
            None,
            "fewer episodes than the window"
        );
    }

    #[test]
    fn the_rolling_accuracy_counts_the_last_window() {
        let s = [true, false, true, true];
        assert_eq!(rolling_accuracy(&s, 2), vec![1.0, 0.5, 0.5, 1.0]);
        assert_eq!(rolling_accuracy(&s, 10), vec![1.0, 0.5, 2.0 / 3.0, 0.75]);
    }
}
