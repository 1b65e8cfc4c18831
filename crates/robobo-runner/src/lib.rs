//! The experiment runner of robobo-lab, as a library: a grid of tasks x reward functions x seeds, run in
//! parallel with one learner thread per run, resumable, in shards or as SLURM job arrays, merged, reported.
//! The `robobo-lab` command line is a thin layer over it.
//!
//! - [`Preset`] (`scenarios/grids/*.ron`) names the tasks, reward variants, agent, seeds and budget;
//!   [`validate`] loads every file and binds every machine to every task before anything runs, into a
//!   [`Validated`] grid.
//! - [`run_grid`] runs it ([`GridOptions`]: output directory, [`Shard`], resume, jobs, [`CodeVersion`]),
//!   [`run_grid_with_progress`] with a progress bar; [`write_report`] and [`collect_results`] turn the
//!   finished runs into `robobo-report`'s report. [`merge`] joins slices, [`write_slurm_scripts`] writes SLURM job arrays of slices and their merge job.
//! - [`evaluate_run_dir`], [`load_trained`]: a finished run's checkpoint, greedily; [`render_episode`]:
//!   a GIF or PNG of an episode; [`calibrate`]: a task's scale before any training.
//! - [`new_agent`] builds the DQN for a composed task (`robobo_compose::ShapedTask`).
//! - [`Error`]: the crate's one error type.
//!
//! # Example
//!
//! The smoke preset (every reward machine on every task, a few episodes) into a directory, then its
//! report; `examples/grid_from_rust.rs` is the same as a program.
//!
//! ```no_run
//! use robobo_compose::{Kind, Scenarios};
//! use robobo_runner::{CodeVersion, GridOptions, Preset, Shard, collect_results, run_grid, validate, write_report};
//!
//! let scenarios = Scenarios::new("scenarios");
//! let grid = validate(Preset::load(&scenarios.resolve(Kind::Grid, "smoke")?)?, &scenarios)?;
//! let out = std::path::PathBuf::from("runs/smoke-from-rust");
//! let options = GridOptions {
//!     out: out.clone(),
//!     shard: Shard::WHOLE,
//!     resume: false,
//!     overwrite: true,
//!     jobs: 2,
//!     code: CodeVersion::of_runner(),
//! };
//! let outcome = run_grid(&grid, &options, |_event| {})?;
//! write_report(&out, &collect_results(std::slice::from_ref(&out))?)?;
//! assert_eq!(outcome.results.len(), 9);
//! # Ok::<(), robobo_runner::Error>(())
//! ```
//!
//! Layout of a grid's output directory (`runs/<preset>/` by default):
//! - `slice.json`: the manifest ([`SliceManifest`]): the preset's name and content hashes, the code version,
//!   which slice (`--shard K/N`) and which runs; `merge` joins only slices whose manifests agree;
//! - `runs/<task>__<reward>__s<seed>/`: `config.ron` (the run's exact configuration, with the text of its
//!   task, machine and agent files), `episodes.csv`, `checkpoint/`, and `result.json`, written last: a run
//!   with a `result.json` is finished, and `--resume` skips it;
//! - `gifs/<task>__<reward>.gif`: the final greedy policy of each cell's first seed;
//! - the report: `summary.csv`, `summary.md`, `plots/learning_curve_<task>.png`, `plots/overview.png`,
//!   `report.html`.
//!
//! Every file is written atomically (a temporary file, then a rename), so an interrupted grid (Ctrl-C,
//! `kill -9`) leaves finished runs whole and unfinished ones without a result, to be redone.

#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used, clippy::panic))]
#![deny(missing_docs)]

mod calibrate;
mod error;
pub mod files;
mod gif;
mod learner;
mod plan;
mod preset;
mod progress;
mod record;
mod render;
mod results;
mod run;
mod slice;
mod slurm;

use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::Instant;

pub use plan::{RunKey, Shard, ShardSpec, SlurmArrayError, runs_of, task_label};
pub use preset::{MAX_EPISODES, MAX_SEEDS, Preset, PresetFile, RewardVariant};
pub use record::{EpisodeFigures, EpisodeRow, RunResult, read_episodes};
pub use results::{
    EvalReport, GreedyEpisode, GreedyTrace, MergeOutcome, collect_results, describe, evaluate_run_dir,
    greedy_trace, merge, write_report,
};
pub use run::{
    EVAL_SEED_BASE, Evaluation, PROBE_SEED_BASE, PROBE_SIZE, PROBE_STRIDE, RunConfig, RunSetup, TrainedRun,
    Validated, episode_seed, evaluate, load_trained, probe_set, validate,
};
pub use slice::{CodeVersion, SLICE_FILE, SliceManifest};
pub use slurm::{
    ArrayPart, SLURM_DEFAULT_MAX_ARRAY_SIZE, SlurmOptions, SlurmScripts, Submitted, array_parts,
    max_array_size_from_scontrol, parse_max_array_size, submit as submit_slurm,
    write_scripts as write_slurm_scripts,
};

pub use calibrate::{Bounce, Calibration, Ceiling, PolicyFigures, calibrate, ceiling};
pub use error::{Error, Result, read_text};
pub use learner::{check_agent, new_agent};
pub use progress::run_grid_with_progress;
pub use render::{Policy, RenderOptions, RenderSummary, render_episode};

/// How to run a grid.
#[derive(Debug, Clone)]
pub struct GridOptions {
    /// The output directory.
    pub out: PathBuf,
    /// Which slice of the grid to run.
    pub shard: Shard,
    /// Continue an interrupted grid: finished runs are kept, not redone.
    pub resume: bool,
    /// Delete earlier results in `out` and start over.
    pub overwrite: bool,
    /// How many runs at once (one thread each).
    pub jobs: usize,
    /// The code that runs the grid, recorded in its `slice.json`: `merge` and `--resume` refuse slices
    /// of other code.
    pub code: CodeVersion,
}

/// What happened to one run of a grid, as the progress reporter is told.
#[derive(Debug, Clone)]
pub enum RunEvent<'a> {
    /// The run was finished by an earlier invocation and is kept.
    Kept(&'a RunResult),
    /// The run has just finished.
    Finished(&'a RunResult),
    /// The run failed.
    Failed(&'a RunKey, &'a Error),
}

/// The outcome of [`run_grid`]: every finished run of the shard, in plan order.
#[derive(Debug, Clone)]
pub struct GridOutcome {
    /// The results, in plan order.
    pub results: Vec<RunResult>,
    /// How many runs were kept from an earlier invocation.
    pub kept: usize,
    /// How many runs were run now.
    pub ran: usize,
}

/// The directory of the run with id `id` ([`RunKey::id`], [`RunResult::id`]) under the grid's output
/// directory.
pub fn run_dir(out: &Path, id: &str) -> PathBuf {
    out.join("runs").join(id)
}

/// Reads a finished run's result, if it has one.
pub fn read_result(dir: &Path) -> Result<Option<RunResult>> {
    let path = dir.join("result.json");
    match std::fs::read(&path) {
        Ok(bytes) => serde_json::from_slice(&bytes)
            .map(Some)
            .map_err(|e| Error::Invalid(format!("{}: not a run result ({e})", path.display()))),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(e) => Err(Error::io(path, e)),
    }
}

/// Runs the shard of the validated grid `grid` into `options.out`, telling `on_event` about every run.
///
/// Refuses to start over an output directory with results unless `resume` (keep them) or `overwrite`
/// (delete them) is set. A run whose `config.ron` differs from what the grid would run now is an error
/// under `resume`: its results belong to another configuration. So is a `slice.json` of another grid, code
/// version or `--shard`; otherwise the slice's manifest is written before the first run.
pub fn run_grid(
    grid: &Validated,
    options: &GridOptions,
    on_event: impl Fn(RunEvent<'_>) + Sync,
) -> Result<GridOutcome> {
    let runs_root = options.out.join("runs");
    if runs_root.exists() && !options.resume {
        if options.overwrite {
            std::fs::remove_dir_all(&runs_root).map_err(|e| Error::io(&runs_root, e))?;
        } else {
            return Err(Error::Invalid(format!(
                "{} already holds results: pass --resume to continue that grid, --overwrite to start over, \
                 or --out to write elsewhere",
                options.out.display()
            )));
        }
    }
    std::fs::create_dir_all(&runs_root).map_err(|e| Error::io(&runs_root, e))?;
    let manifest = SliceManifest::new(grid, options.shard, &options.code);
    let found = SliceManifest::read(&options.out)?.filter(|_| options.resume);
    if let Some(found) = &found {
        if let Some(difference) = found.difference(&manifest) {
            return Err(Error::Invalid(format!(
                "{} belongs to another grid or code version ({difference}): run with --overwrite, or \
                 into another --out",
                options.out.join(SLICE_FILE).display()
            )));
        }
        if found.shard != manifest.shard {
            return Err(Error::Invalid(format!(
                "{} holds slice {} of this grid, not {}: resume it with --shard {}",
                options.out.display(),
                found.shard,
                manifest.shard,
                found.shard
            )));
        }
    }

    let setups: Vec<RunSetup> = options
        .shard
        .select(runs_of(&grid.preset))
        .into_iter()
        .map(|k| grid.setup(k))
        .collect();
    let mut slots: Vec<Option<RunResult>> = vec![None; setups.len()];
    let mut todo = Vec::new();
    for (i, setup) in setups.iter().enumerate() {
        let dir = run_dir(&options.out, &setup.key.id());
        match read_result(&dir)? {
            Some(result) => {
                setup.check_same_config(&dir)?;
                on_event(RunEvent::Kept(&result));
                slots[i] = Some(result);
            }
            None => todo.push(i),
        }
    }
    let kept = setups.len() - todo.len();
    // Written once the kept runs are known to be of this configuration: a refused resume leaves no
    // manifest of its own behind (a resumed slice's agrees with it already).
    if found.is_none() {
        manifest.write(&options.out)?;
    }

    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(options.jobs.max(1))
        .thread_name(|i| format!("run-{i}"))
        .build()
        .map_err(|e| Error::Invalid(format!("cannot start {} worker threads: {e}", options.jobs)))?;
    let finished: Mutex<Vec<(usize, RunResult)>> = Mutex::new(Vec::new());
    let failures: Mutex<Vec<String>> = Mutex::new(Vec::new());
    let gifs = options.out.join("gifs");
    pool.scope(|scope| {
        for &i in &todo {
            let setup = &setups[i];
            let (finished, failures, on_event, gifs) = (&finished, &failures, &on_event, &gifs);
            let out = &options.out;
            scope.spawn(move |_| {
                let started = Instant::now();
                let gif = (setup.key.seed == grid.preset.file.first_seed && grid.preset.file.gifs)
                    .then(|| gifs.join(format!("{}.gif", setup.key.cell())));
                match run::execute(setup, &run_dir(out, &setup.key.id()), gif.as_deref(), started) {
                    Ok(result) => {
                        on_event(RunEvent::Finished(&result));
                        finished
                            .lock()
                            .unwrap_or_else(|p| p.into_inner())
                            .push((i, result));
                    }
                    Err(error) => {
                        on_event(RunEvent::Failed(&setup.key, &error));
                        failures
                            .lock()
                            .unwrap_or_else(|p| p.into_inner())
                            .push(format!("{}: {error}", setup.key.id()));
                    }
                }
            });
        }
    });
    let failures = failures.into_inner().unwrap_or_else(|p| p.into_inner());
    if !failures.is_empty() {
        return Err(Error::Invalid(format!(
            "{} run(s) failed:\n  {}",
            failures.len(),
            failures.join("\n  ")
        )));
    }
    let ran = todo.len();
    for (i, result) in finished.into_inner().unwrap_or_else(|p| p.into_inner()) {
        slots[i] = Some(result);
    }
    Ok(GridOutcome {
        results: slots.into_iter().flatten().collect(),
        kept,
        ran,
    })
}
