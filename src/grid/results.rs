//! Reading finished runs back: describing them, merging slices, evaluating checkpoints, writing the report.

use std::fmt;
use std::path::{Path, PathBuf};

use super::read_result;
use super::record::RunResult;
use super::run::{EVAL_SEED_BASE, evaluate, load_trained};
use crate::error::{Error, Result};
use crate::report::{ReportOptions, RunSeries};

/// One line about a finished run: its id, final metric, evaluation collisions, steps and wall time.
pub fn describe(result: &RunResult) -> String {
    format!(
        "{}: {} {:.3}{} (greedy, mean of {}), {:.2} collisions/episode, {} steps in {} episodes, {:.1} s",
        result.id,
        result.metric,
        result.final_metric,
        if result.metric_unit == "m" { " m" } else { "" },
        result.eval_metric.len(),
        result.eval_collisions,
        result.total_steps,
        result.episodes,
        result.wall_s
    )
}

/// Every finished run under the output directories `dirs` (each a grid's `--out`), sorted by id; a run
/// found in two directories must have the same result in both.
pub fn collect_results(dirs: &[PathBuf]) -> Result<Vec<RunResult>> {
    let mut results: Vec<RunResult> = Vec::new();
    for dir in dirs {
        let runs = dir.join("runs");
        let entries = std::fs::read_dir(&runs).map_err(|e| Error::io(&runs, e))?;
        let mut paths: Vec<PathBuf> = entries.flatten().map(|entry| entry.path()).collect();
        paths.sort();
        for path in paths {
            if let Some(result) = read_result(&path)? {
                match results.iter().find(|r| r.id == result.id) {
                    Some(other) if other != &result => {
                        return Err(Error::Invalid(format!(
                            "run {} has different results in two of the merged directories",
                            result.id
                        )));
                    }
                    Some(_) => {}
                    None => results.push(result),
                }
            }
        }
    }
    results.sort_by(|a, b| a.id.cmp(&b.id));
    Ok(results)
}

/// Writes the report of `results` into `out`: `summary.csv`, `summary.md`, the learning curves, the
/// overview and `report.html` (which shows the GIFs under `out/gifs/`).
pub fn write_report(out: &Path, results: &[RunResult]) -> Result<()> {
    let series: Vec<RunSeries> = results
        .iter()
        .map(|r| RunSeries {
            task: r.task.clone(),
            reward: r.reward.clone(),
            seed: r.seed,
            metric_name: if r.metric_unit == "m" {
                format!("{}_m", r.metric)
            } else {
                r.metric.clone()
            },
            per_episode: r.training_metric.clone(),
            final_metric: r.final_metric,
        })
        .collect();
    crate::report::write_report(out, &series, &ReportOptions::default())?;
    // The task metrics besides the primary one (collisions for every task, time to deliver for push_home)
    // follow the primary table in summary.md.
    let path = out.join("summary.md");
    let mut text = std::fs::read_to_string(&path).map_err(|e| Error::io(&path, e))?;
    text.push_str(&secondary_metrics_markdown(results));
    crate::report::write_atomic(&path, text.as_bytes())?;
    Ok(())
}

/// The secondary task metrics of every cell, from the greedy evaluation episodes, as Markdown: collisions
/// per episode (lower is better), and for tasks where a block can be delivered, the delivery rate and the
/// median step of delivery over the episodes that delivered.
pub fn secondary_metrics_markdown(results: &[RunResult]) -> String {
    let mut tasks: Vec<&str> = results.iter().map(|r| r.task.as_str()).collect();
    tasks.sort();
    tasks.dedup();
    let mut md = String::from(
        "\n## Secondary task metrics (greedy evaluation)\n\nCollisions: agent steps in contact with a wall or \
         obstacle, per episode, mean over seeds (lower is better). Steps to deliver: median over the \
         evaluation episodes that delivered (lower is better).\n",
    );
    for task in tasks {
        let runs: Vec<&RunResult> = results.iter().filter(|r| r.task == task).collect();
        let delivers = runs
            .iter()
            .any(|r| r.eval_steps_to_deliver.iter().any(Option::is_some))
            || task.contains("push");
        md.push_str(&format!(
            "\n### {task}\n\n| reward | seeds | collisions / episode |"
        ));
        md.push_str(if delivers {
            " delivered | steps to deliver |\n| --- | ---: | ---: | ---: | ---: |\n"
        } else {
            "\n| --- | ---: | ---: |\n"
        });
        let mut rewards: Vec<&str> = runs.iter().map(|r| r.reward.as_str()).collect();
        rewards.sort();
        rewards.dedup();
        for reward in rewards {
            let cell: Vec<&&RunResult> = runs.iter().filter(|r| r.reward == reward).collect();
            let collisions = cell.iter().map(|r| r.eval_collisions).sum::<f64>() / cell.len() as f64;
            md.push_str(&format!("| {reward} | {} | {collisions:.2} |", cell.len()));
            if delivers {
                let episodes: Vec<Option<u32>> = cell
                    .iter()
                    .flat_map(|r| r.eval_steps_to_deliver.iter().copied())
                    .collect();
                let mut steps: Vec<f64> = episodes.iter().flatten().map(|&s| f64::from(s)).collect();
                steps.sort_by(f64::total_cmp);
                let median =
                    crate::report::median(&steps).map_or_else(|| "-".to_string(), |m| format!("{m:.0}"));
                md.push_str(&format!(" {}/{} | {median} |", steps.len(), episodes.len()));
            }
            md.push('\n');
        }
    }
    md
}

/// Joins grid slices: copies every finished run (and every GIF) of `slices` into `out`, then writes the
/// report of all of them. Returns the merged results.
pub fn merge(slices: &[PathBuf], out: &Path) -> Result<Vec<RunResult>> {
    let results = collect_results(slices)?;
    for slice in slices {
        if same_dir(slice, out) {
            continue;
        }
        for result in &results {
            let from = slice.join("runs").join(&result.id);
            let to = out.join("runs").join(&result.id);
            if from.join("result.json").is_file() && !to.join("result.json").is_file() {
                copy_dir(&from, &to)?;
            }
        }
        let gifs = slice.join("gifs");
        if gifs.is_dir() {
            copy_dir(&gifs, &out.join("gifs"))?;
        }
    }
    let merged = collect_results(&[out.to_path_buf()])?;
    write_report(out, &merged)?;
    Ok(merged)
}

fn same_dir(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    }
}

/// Copies directory `from` into `to` (recursively), leaving files already in `to` alone.
fn copy_dir(from: &Path, to: &Path) -> Result<()> {
    std::fs::create_dir_all(to).map_err(|e| Error::io(to, e))?;
    let entries = std::fs::read_dir(from).map_err(|e| Error::io(from, e))?;
    for entry in entries {
        let entry = entry.map_err(|e| Error::io(from, e))?;
        let (source, target) = (entry.path(), to.join(entry.file_name()));
        if source.is_dir() {
            copy_dir(&source, &target)?;
        } else if !target.exists() {
            std::fs::copy(&source, &target).map_err(|e| Error::io(&target, e))?;
        }
    }
    Ok(())
}

/// A greedy evaluation of a trained run on fresh seeds.
#[derive(Debug, Clone, PartialEq)]
pub struct EvalReport {
    /// The run's id.
    pub id: String,
    /// The primary metric's name.
    pub metric: String,
    /// The seeds evaluated on.
    pub seeds: Vec<u64>,
    /// The primary metric per episode.
    pub per_episode: Vec<f64>,
    /// Mean collisions per episode.
    pub collisions: f64,
}

impl fmt::Display for EvalReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let mean = self.per_episode.iter().sum::<f64>() / self.per_episode.len().max(1) as f64;
        writeln!(f, "{}: greedy evaluation on {} seeds", self.id, self.seeds.len())?;
        for (seed, value) in self.seeds.iter().zip(&self.per_episode) {
            writeln!(f, "  seed {seed}: {} {value:.3}", self.metric)?;
        }
        write!(
            f,
            "mean {} {mean:.3}, {:.2} collisions/episode",
            self.metric, self.collisions
        )
    }
}

/// Evaluates the run in `dir` greedily on `episodes` seeds that training and the grid's evaluation never
/// used (they follow the grid's evaluation seeds).
pub fn evaluate_run_dir(dir: &Path, episodes: u32) -> Result<EvalReport> {
    let mut trained = load_trained(dir)?;
    let seeds: Vec<u64> = (0..u64::from(episodes))
        .map(|i| EVAL_SEED_BASE + 500_000 + i)
        .collect();
    let evaluation = evaluate(&mut trained.dqn, &mut trained.env, &seeds, &trained.config.id)?;
    let (metric, _) = trained.task.kind.primary_metric();
    Ok(EvalReport {
        id: trained.config.id,
        metric: metric.to_string(),
        seeds,
        collisions: evaluation.mean_collisions(),
        per_episode: evaluation.metric,
    })
}
