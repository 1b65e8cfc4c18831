//! Reading finished runs back: describing them, merging slices, evaluating checkpoints, writing the report.

use std::fmt;
use std::path::{Path, PathBuf};

use super::plan::Shard;
use super::read_result;
use super::record::RunResult;
use super::run::{EVAL_SEED_BASE, agent_error, evaluate, load_trained};
use super::slice::{SLICE_FILE, SliceManifest, manifest_path};
use crate::error::{Error, Result};
use crate::files::{copy_atomic, is_temporary, remove_temporaries};
use robobo_report::{ReportOptions, RunSeries};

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
    let series: Vec<RunSeries> = results.iter().map(RunResult::series).collect();
    robobo_report::write_report(out, &series, &ReportOptions::default())?;
    Ok(())
}

/// What [`merge`] did.
#[derive(Debug, Clone)]
pub struct MergeOutcome {
    /// Every finished run now in the merged directory, sorted by id.
    pub results: Vec<RunResult>,
    /// How many runs were copied now.
    pub copied: usize,
    /// How many runs the merged directory already held whole (from an earlier, maybe interrupted, merge).
    pub kept: usize,
    /// The grid's runs that no slice holds finished, each with the slice that should hold it.
    pub missing: Vec<String>,
}

/// Joins grid slices into `out`: checks that every slice's manifest (`slice.json`) names the same grid and
/// code version, copies every finished run and every GIF into `out`, then writes the report of all of them.
///
/// Every file is copied atomically ([`copy_atomic`]), a run's `result.json` last, after its `config.ron`,
/// `episodes.csv` and `checkpoint/`: a run directory in `out` is complete exactly when its `result.json`
/// exists. So merging again after an interrupted merge converges: a complete run is kept (its
/// `result.json` must equal the slice's), an incomplete one is deleted and copied again, and the
/// temporaries a killed copy left are removed. The result is byte for byte that of an uninterrupted merge.
///
/// Runs of the grid that no slice holds finished are refused, by id, unless `allow_missing`, when they are
/// listed in [`MergeOutcome::missing`] and the report covers the others.
pub fn merge(slices: &[PathBuf], out: &Path, allow_missing: bool) -> Result<MergeOutcome> {
    let Some(first) = slices.first() else {
        return Err(Error::Invalid("merge needs at least one slice directory".into()));
    };
    let reference = read_manifest(first)?;
    for slice in &slices[1..] {
        let manifest = read_manifest(slice)?;
        reference.check_same_grid(&manifest_path(first), &manifest, &manifest_path(slice))?;
    }
    match SliceManifest::read(out)? {
        Some(found) => found.check_same_grid(&manifest_path(out), &reference, &manifest_path(first))?,
        None if out.join("runs").exists() => {
            return Err(Error::Invalid(format!(
                "{} holds runs but no {SLICE_FILE}: it is not a merge of this grid; merge into another --out",
                out.display()
            )));
        }
        None => {}
    }

    let results = collect_results(slices)?;
    if let Some(stray) = results.iter().find(|r| !reference.grid.contains(&r.id)) {
        return Err(Error::Invalid(format!(
            "run {} is not a run of grid {:?} ({} runs), which the slices' manifests describe",
            stray.id,
            reference.preset,
            reference.grid.len()
        )));
    }
    let missing = missing_runs(&reference, &results, slices)?;
    if !missing.is_empty() && !allow_missing {
        return Err(Error::Invalid(format!(
            "the slices do not cover grid {:?}: {} of its {} runs are missing (rerun those slices, or \
             merge with --allow-missing):\n  {}",
            reference.preset,
            missing.len(),
            reference.grid.len(),
            missing.join("\n  ")
        )));
    }

    create_dir(out)?;
    reference.whole().write(out)?;
    for dir in [out.to_path_buf(), out.join("plots"), out.join("gifs")] {
        remove_temporaries(&dir)?;
    }
    let runs_out = out.join("runs");
    create_dir(&runs_out)?;
    let (mut copied, mut kept) = (0, 0);
    for result in &results {
        let to = runs_out.join(&result.id);
        let Some(from) = slices
            .iter()
            .map(|slice| slice.join("runs").join(&result.id))
            .find(|dir| dir.join(RESULT_FILE).is_file())
        else {
            continue; // collect_results found it, so some slice has it; unreachable in practice
        };
        if same_dir(&from, &to) {
            kept += 1;
        } else if to.join(RESULT_FILE).is_file() {
            if !same_bytes(&from.join(RESULT_FILE), &to.join(RESULT_FILE))? {
                return Err(Error::Invalid(format!(
                    "{} differs from {}: {} already holds another result of run {}; merge into another --out",
                    to.join(RESULT_FILE).display(),
                    from.join(RESULT_FILE).display(),
                    out.display(),
                    result.id
                )));
            }
            kept += 1;
        } else {
            copy_run(&from, &to)?;
            copied += 1;
        }
    }
    for slice in slices {
        copy_gifs(&slice.join("gifs"), &out.join("gifs"))?;
    }
    let merged = collect_results(&[out.to_path_buf()])?;
    write_report(out, &merged)?;
    Ok(MergeOutcome {
        results: merged,
        copied,
        kept,
        missing,
    })
}

/// A run's result file, the last one written or copied.
const RESULT_FILE: &str = "result.json";

fn read_manifest(slice: &Path) -> Result<SliceManifest> {
    SliceManifest::read(slice)?.ok_or_else(|| {
        Error::Invalid(format!(
            "{} has no {SLICE_FILE}, so nothing says which grid and code version it is a slice of: is it \
             the --out of `robobo-lab grid` (of a version that writes {SLICE_FILE})?",
            slice.display()
        ))
    })
}

/// The grid's runs that no slice holds finished, each as `<id> (slice K/N)` when the slices agree on N.
fn missing_runs(reference: &SliceManifest, results: &[RunResult], slices: &[PathBuf]) -> Result<Vec<String>> {
    let mut counts = Vec::new();
    for slice in slices {
        let shard: Option<Shard> = read_manifest(slice)?.shard.parse().ok();
        counts.push(shard.map(|s| s.count()));
    }
    counts.dedup();
    let count = match counts.as_slice() {
        [Some(count)] => Some(*count),
        _ => None,
    };
    Ok((reference.grid.iter().enumerate())
        .filter(|(_, id)| !results.iter().any(|r| &r.id == *id))
        .map(|(position, id)| match count {
            Some(n) => format!("{id} (slice {}/{n})", position % n + 1),
            None => id.clone(),
        })
        .collect())
}

/// Copies run directory `from` to `to` (which has no `result.json`): whatever an interrupted copy left in
/// `to` is deleted, then every file is copied atomically, `result.json` last.
fn copy_run(from: &Path, to: &Path) -> Result<()> {
    if to.exists() {
        std::fs::remove_dir_all(to).map_err(|e| Error::io(to, e))?;
    }
    copy_tree(from, to, RESULT_FILE)?;
    copy_atomic(&from.join(RESULT_FILE), &to.join(RESULT_FILE))?;
    Ok(())
}

/// Copies the files of `from` into `to`, recursively and in name order, each atomically, except the file
/// `skip` at the top and the temporaries of atomic writes.
fn copy_tree(from: &Path, to: &Path, skip: &str) -> Result<()> {
    create_dir(to)?;
    for entry in sorted_entries(from)? {
        let (name, source) = (entry.file_name(), entry.path());
        if name == skip || is_temporary(&name) {
            continue;
        }
        if source.is_dir() {
            copy_tree(&source, &to.join(&name), "")?;
        } else {
            copy_atomic(&source, &to.join(&name))?;
        }
    }
    Ok(())
}

/// Copies every GIF of `from` (if it exists) that `to` lacks or holds with other bytes.
fn copy_gifs(from: &Path, to: &Path) -> Result<()> {
    if !from.is_dir() || same_dir(from, to) {
        return Ok(());
    }
    create_dir(to)?;
    for entry in sorted_entries(from)? {
        let (name, source) = (entry.file_name(), entry.path());
        let target = to.join(&name);
        if is_temporary(&name) || !source.is_file() {
            continue;
        }
        if !target.is_file() || !same_bytes(&source, &target)? {
            copy_atomic(&source, &target)?;
        }
    }
    Ok(())
}

fn sorted_entries(dir: &Path) -> Result<Vec<std::fs::DirEntry>> {
    let entries = std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))?;
    let mut entries: Vec<std::fs::DirEntry> = entries
        .collect::<std::io::Result<_>>()
        .map_err(|e| Error::io(dir, e))?;
    entries.sort_by_key(|e| e.file_name());
    Ok(entries)
}

fn same_bytes(a: &Path, b: &Path) -> Result<bool> {
    let read = |p: &Path| std::fs::read(p).map_err(|e| Error::io(p, e));
    Ok(read(a)? == read(b)?)
}

fn create_dir(dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))
}

fn same_dir(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    }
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

/// One greedy episode of a run, step by step: what a bundle's runner must reproduce.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct GreedyEpisode {
    /// The episode's seed.
    pub seed: u64,
    /// The action taken at each step, in order.
    pub actions: Vec<usize>,
    /// The reward machine's phase the policy saw at each step (index into the machine's phases), whether
    /// or not it observes it.
    pub phases: Vec<usize>,
    /// The task metric the episode reached.
    pub metric: f64,
}

/// A run's greedy evaluation episodes, on the run's own evaluation seeds, as `reference.json` of an
/// exported bundle holds them.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct GreedyTrace {
    /// The run's id.
    pub run: String,
    /// The task metric's name.
    pub metric: String,
    /// The episodes, in seed order.
    pub episodes: Vec<GreedyEpisode>,
}

/// Plays the run in `dir` greedily on its evaluation seeds (those of its `result.json`'s `eval_metric`)
/// and records every action.
pub fn greedy_trace(dir: &Path) -> Result<GreedyTrace> {
    let mut trained = load_trained(dir)?;
    let action = robobo_sim::signal_index("action").unwrap_or(usize::MAX);
    let mut episodes = Vec::new();
    for i in 0..u64::from(trained.config.eval_episodes) {
        let seed = EVAL_SEED_BASE + i;
        let (mut actions, mut phases) = (Vec::new(), Vec::new());
        trained
            .dqn
            .play(&mut trained.env, seed, agent::Mode::Greedy, |env| {
                // -1 after the reset; the index of the action just taken after each step.
                if let Some(&a) = env.sim().signals().get(action)
                    && a >= 0.0
                {
                    actions.push(a as usize);
                }
                phases.push(env.machine().phase());
                std::ops::ControlFlow::Continue(())
            })
            .map_err(agent_error(&trained.config.id))?;
        // The phase after the last step was seen by no action.
        phases.truncate(actions.len());
        episodes.push(GreedyEpisode {
            seed,
            actions,
            phases,
            metric: trained.env.metrics().primary,
        });
    }
    let (metric, _) = trained.task.kind.primary_metric();
    Ok(GreedyTrace {
        run: trained.config.id,
        metric: metric.to_string(),
        episodes,
    })
}

/// Evaluates the run in `dir` greedily on `episodes` seeds that training and the grid's evaluation never
/// used (they follow the grid's evaluation seeds).
pub fn evaluate_run_dir(dir: &Path, episodes: u32) -> Result<EvalReport> {
    let mut trained = load_trained(dir)?;
    let seeds: Vec<u64> = (0..u64::from(episodes))
        .map(|i| EVAL_SEED_BASE + 500_000 + i)
        .collect();
    let evaluation = evaluate(
        &mut trained.dqn,
        &mut trained.env,
        &seeds,
        &trained.config.id,
        None,
    )?;
    let (metric, _) = trained.task.kind.primary_metric();
    Ok(EvalReport {
        id: trained.config.id,
        metric: metric.to_string(),
        seeds,
        collisions: evaluation.mean_collisions(),
        per_episode: evaluation.metric,
    })
}
