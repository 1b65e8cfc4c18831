//! The `robobo-lab` command line.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use clap::{Parser, Subcommand, ValueEnum};
use robobo_compose::{Kind, Scenarios};
use robobo_runner::{self as grid, CodeVersion, GridOptions, Shard, ShardSpec};

mod learn_cli;
mod machine_cli;
mod repro_cli;
mod signals_csv;

/// The code this binary was built from: the crate version and the git commit (`build.rs`), as a grid
/// slice's manifest records them.
fn code_version() -> CodeVersion {
    CodeVersion::new(env!("CARGO_PKG_VERSION"), env!("ROBOBO_LAB_GIT_COMMIT"))
}

/// `robobo-lab --version`: the crate version and the git commit, as a grid slice's manifest records them.
static VERSION: std::sync::LazyLock<String> = std::sync::LazyLock::new(|| code_version().to_string());

/// Reward-shaping research on a simulated Robobo.
#[derive(Debug, Parser)]
#[command(name = "robobo-lab", version = VERSION.as_str(), about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Run the grid: every reward function on every task over several seeds, then write the report.
    Grid(GridArgs),
    /// Train one cell from one seed (a grid of one run) into `--out`.
    Train(TrainArgs),
    /// Write a trained run's policy bundle: weights (`policy.npz`), a JSON manifest, and the pure-Python
    /// runner `robobo_policy.py` that acts on the course's `IRobobo` (the real Robobo, CoppeliaSim,
    /// `robobo_lab.SimulationRobobo`) with numpy alone; also `reference.json`, the run's greedy evaluation
    /// step by step. Only runs trained with `deployable: true` export (`--preset deploy` or `deploy-smoke`).
    Export {
        /// The run's directory, e.g. `runs/deploy/runs/collect__observation__s0`.
        run: PathBuf,
        /// The bundle's directory (created; its files of the same names are replaced).
        #[arg(long)]
        out: PathBuf,
    },
    /// Evaluate a trained run's checkpoint greedily on fresh seeds.
    Eval {
        /// The run's directory (with `config.ron` and `checkpoint/`), e.g.
        /// `runs/quick/runs/collect__observation__s0`.
        run: PathBuf,
        /// Greedy episodes to run.
        #[arg(long, default_value_t = 10)]
        episodes: u32,
    },
    /// Join the results of grid slices (`--shard K/N` runs) into one directory and write its report.
    ///
    /// Refuses slices of different presets, input files or code versions (each slice's `slice.json`), and
    /// names the runs no slice holds. Resumable: merging again after an interrupted merge completes it.
    Merge {
        /// Where the merged grid is written.
        #[arg(long)]
        out: PathBuf,
        /// Merge and report what the slices hold even when some runs of the grid are missing (they are
        /// listed on standard error).
        #[arg(long)]
        allow_missing: bool,
        /// The slices' output directories.
        #[arg(required = true)]
        slices: Vec<PathBuf>,
    },
    /// Write (and with `--submit` submit) SLURM jobs for a grid: a job array running its slices into
    /// `DIR/slices/`, and a merge job, after all of them, joining them into `DIR` with the report.
    Slurm(SlurmArgs),
    /// Validate a reward machine file: a one-line summary (and any warnings), or the error with its
    /// file:line:column and a non-zero exit.
    Check {
        /// The machine file, e.g. `scenarios/rewards/state_machine.ron`.
        file: PathBuf,
    },
    /// Print a reward machine as Graphviz DOT (fallbacks dashed, phases with terminal conditions
    /// double-bordered): `robobo-lab dot FILE.ron | dot -Tpng > machine.png`.
    Dot {
        /// The machine file.
        file: PathBuf,
    },
    /// Print a reward machine in the reference implementation's text format (`.txt`: initial state,
    /// terminal states, `(u1, u2, 'dnf', ConstantRewardFunction(r))` lines) as the equivalent RON.
    ImportRm {
        /// The `.txt` machine.
        file: PathBuf,
        /// Where the reference's code and comments disagree: `reference` (what its code does) or
        /// `as-commented` (what its comments say).
        #[arg(long, value_enum, default_value_t = SemanticsArg::Reference)]
        semantics: SemanticsArg,
        /// Add `shaping: Automatic(gamma: G)`: potentials by value iteration with this discount.
        #[arg(long, value_name = "G")]
        automatic_shaping: Option<f64>,
    },
    /// Step a reward machine (RON or `.txt`) through a CSV of recorded signals (header = signal names,
    /// one row per step) and write the trace as CSV: phases, reward, each term's reward, what fired.
    Trace {
        /// The machine file.
        machine: PathBuf,
        /// The signals, one row per step.
        signals: PathBuf,
        /// Write the trace here instead of to standard output.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Start a new episode on each row where this column is true (non-zero). An episode also starts
        /// after a row that ended one.
        #[arg(long, value_name = "COLUMN")]
        reset_on: Option<String>,
        /// The discount used for shaping.
        #[arg(long, default_value_t = 0.99)]
        gamma: f64,
    },
    /// Infer the smallest reward machine that explains a CSV of labelled, rewarded steps and write it as
    /// RON (`.ron`) or in the reference's text format (`.txt`).
    ///
    /// The CSV is the one `trace` reads; the labels are its boolean columns (or `--labels`). Traced over
    /// the same CSV (with the same `--reset-on`), the machine pays every row's reward (within
    /// `--tolerance`) and ends the episodes exactly on the `--terminated` rows, and no machine with fewer
    /// states does. Prints one line: the states, episodes, steps, labels and the time taken. On any error
    /// nothing is written.
    LearnMachine(learn_cli::LearnMachineArgs),
    /// Measure a crate's hot paths; prints one `name value unit` line per figure (medians).
    Bench {
        /// Which crate to measure.
        target: BenchTarget,
        /// How many runs each median is taken over.
        #[arg(long, default_value_t = 5)]
        runs: usize,
    },
    /// Play one episode of a task and save it: a GIF of the top-down view with the camera's image inset
    /// (`--out ep.gif`), or a PNG of the last frame (`--out ep.png`).
    Render(RenderArgs),
    /// A task's scale before any training: a random policy, the hand-written controller and the ceiling
    /// over the same seeds, for the primary and secondary metrics, as a Markdown table.
    Calibrate {
        /// The task: a name under `scenarios/tasks/` or a path.
        #[arg(long, default_value = "explore")]
        task: String,
        /// Episodes per policy (seeds 0..N).
        #[arg(long, default_value_t = 20)]
        seeds: u64,
        /// Where task names are looked up.
        #[arg(long, default_value = "scenarios")]
        scenarios: PathBuf,
    },
    /// Regenerate a source paper's study: `robobo-lab repro seed000` (tables, tests and plots).
    Repro(repro_cli::ReproArgs),
}

#[derive(Debug, clap::Args)]
struct RenderArgs {
    /// The task: a name under `scenarios/tasks/` or a path. Required with `--policy random`; a trained
    /// run plays its own task.
    #[arg(long)]
    task: Option<String>,
    /// Who acts: `random` (uniform random actions from the seed), or a trained run's directory (its greedy
    /// policy), e.g. `runs/quick/runs/push_home__state_machine__s0`.
    #[arg(long, default_value = "random")]
    policy: String,
    /// The episode seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// The output file, `.gif` or `.png`.
    #[arg(long, default_value = "ep.gif")]
    out: PathBuf,
    /// Frame size in pixels.
    #[arg(long, default_value_t = 400)]
    size: u32,
    /// At most this many steps (the task's time limit ends the episode earlier).
    #[arg(long, default_value_t = 1000)]
    max_steps: u32,
    /// Where task names are looked up.
    #[arg(long, default_value = "scenarios")]
    scenarios: PathBuf,
}

#[derive(Debug, clap::Args)]
struct GridArgs {
    /// The grid preset: a name under `scenarios/grids/` (quick, paper, smoke) or a path to a .ron file.
    #[arg(long, default_value = "quick")]
    preset: String,
    /// The output directory; default `runs/<preset>`.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Continue an interrupted grid: finished runs are kept, unfinished ones redone.
    #[arg(long, conflicts_with = "overwrite")]
    resume: bool,
    /// Delete the results already in the output directory and start over.
    #[arg(long)]
    overwrite: bool,
    /// Run slice K of N of the grid (for a cluster's job array), or `slurm`: the slice of this SLURM
    /// array task (from SLURM_ARRAY_TASK_ID, _MIN and _COUNT; the default inside an array task). Join the
    /// slices with `merge`.
    #[arg(long)]
    shard: Option<ShardSpec>,
    /// Runs at once, one thread each; default: SLURM_CPUS_PER_TASK inside a SLURM job, else the number of
    /// cores.
    #[arg(long)]
    jobs: Option<usize>,
    /// Where task, reward, agent and grid names are looked up.
    #[arg(long, default_value = "scenarios")]
    scenarios: PathBuf,
}

#[derive(Debug, clap::Args)]
struct SlurmArgs {
    /// The grid preset: a name under `scenarios/grids/` (quick, paper, smoke) or a path to a .ron file.
    preset: String,
    /// The grid's directory on the file system the compute nodes share: slices go to `DIR/slices/`, the
    /// scripts and logs to `DIR/slurm/`, the merged grid and its report to `DIR`.
    #[arg(long)]
    out: PathBuf,
    /// How many slices (array tasks); default: enough for one run per CPU of each slice.
    #[arg(long)]
    tasks: Option<usize>,
    /// At most this many array tasks at once (`--array=...%M`).
    #[arg(long)]
    throttle: Option<usize>,
    /// The partition to run in; default: the site's.
    #[arg(long)]
    partition: Option<String>,
    /// Each job's time limit, in SLURM's format (e.g. `2:00:00`); default: the partition's.
    #[arg(long)]
    time: Option<String>,
    /// CPUs per slice: runs side by side in each slice, one thread each.
    #[arg(long, default_value_t = 1)]
    cpus: usize,
    /// The site's MaxArraySize, when `scontrol show config` cannot tell (it wins over scontrol if given).
    #[arg(long)]
    max_array_size: Option<usize>,
    /// Submit the jobs with `sbatch` (else only write the scripts and print how to submit them).
    #[arg(long)]
    submit: bool,
    /// Where task, reward, agent and grid names are looked up.
    #[arg(long, default_value = "scenarios")]
    scenarios: PathBuf,
}

#[derive(Debug, clap::Args)]
struct TrainArgs {
    /// The task: a name under `scenarios/tasks/` or a path.
    #[arg(long)]
    task: String,
    /// The reward machine: a name under `scenarios/rewards/` or a path.
    #[arg(long)]
    reward: String,
    /// Append the machine's one-hot phase to the observation.
    #[arg(long)]
    phase_observation: bool,
    /// Train on the deployable observation (the course interface's IR sensors), so that `export` can carry
    /// the policy to the robot.
    #[arg(long)]
    deployable: bool,
    /// The agent settings: a name under `scenarios/agents/` or a path.
    #[arg(long, default_value = "quick")]
    agent: String,
    /// Training episodes.
    #[arg(long, default_value_t = 100)]
    episodes: u32,
    /// Greedy evaluation episodes after training.
    #[arg(long, default_value_t = 10)]
    eval_episodes: u32,
    /// The run's seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// The output directory (the run is written under `<out>/runs/`).
    #[arg(long, default_value = "runs/train")]
    out: PathBuf,
    /// Delete earlier results in the output directory.
    #[arg(long)]
    overwrite: bool,
    /// Where names are looked up.
    #[arg(long, default_value = "scenarios")]
    scenarios: PathBuf,
}

#[derive(Debug, Clone, Copy, ValueEnum)]
enum SemanticsArg {
    Reference,
    AsCommented,
}

#[derive(Debug, Clone, Copy, ValueEnum)]
enum BenchTarget {
    Fsm,
    Sim,
    Agent,
    /// A real training run's steps per second beside the sum of its parts measured alone.
    Train,
    /// Inferring a minimal reward machine: time against episodes, states and labels, and the largest
    /// sparse task solved within a minute.
    Inference,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(error) => {
            eprintln!("error: {error:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Grid(args) => run_grid(args)?,
        Command::Train(args) => train(args)?,
        Command::Export { run, out } => export(&run, &out)?,
        Command::Eval { run, episodes } => {
            let report = grid::evaluate_run_dir(&run, episodes)?;
            println!("{report}");
        }
        Command::Merge {
            out,
            allow_missing,
            slices,
        } => {
            let outcome = grid::merge(&slices, &out, allow_missing)?;
            if !outcome.missing.is_empty() {
                eprintln!(
                    "warning: {} runs of the grid are missing:\n  {}",
                    outcome.missing.len(),
                    outcome.missing.join("\n  ")
                );
            }
            println!(
                "merged {} runs into {} ({} copied now, {} already there)",
                outcome.results.len(),
                out.display(),
                outcome.copied,
                outcome.kept
            );
            println!("report: {}", out.join("report.html").display());
        }
        Command::Slurm(args) => slurm(args)?,
        Command::Check { file } => {
            let report = machine_cli::check(&file)?;
            for warning in &report.warnings {
                eprintln!("{warning}");
            }
            println!("{}", report.summary);
        }
        Command::Dot { file } => print!("{}", machine_cli::dot(&file)?),
        Command::ImportRm {
            file,
            semantics,
            automatic_shaping,
        } => {
            let options = reward_fsm::ImportOptions::default()
                .with_semantics(match semantics {
                    SemanticsArg::Reference => reward_fsm::Semantics::Reference,
                    SemanticsArg::AsCommented => reward_fsm::Semantics::AsCommented,
                })
                .with_automatic_shaping(automatic_shaping);
            print!("{}", machine_cli::import_rm(&file, &options)?);
        }
        Command::Trace {
            machine,
            signals,
            out,
            reset_on,
            gamma,
        } => {
            let options = machine_cli::TraceOptions { reset_on, gamma };
            let csv = machine_cli::trace(&machine, &signals, &options)?;
            match out {
                Some(path) => robobo_runner::files::write_atomic(&path, &csv)?,
                None => {
                    use std::io::Write as _;
                    std::io::stdout().write_all(&csv)?;
                }
            }
        }
        Command::LearnMachine(args) => learn_cli::run_cli(&args)?,
        Command::Bench { target, runs } => {
            let figures = match target {
                BenchTarget::Fsm => robobo_bench::fsm::run(runs)?,
                BenchTarget::Sim => robobo_bench::sim::run(runs)?,
                BenchTarget::Agent => robobo_bench::agent::run(runs)?,
                BenchTarget::Train => robobo_bench::train::run(runs, Path::new("scenarios"))?,
                BenchTarget::Inference => robobo_bench::inference::run(runs)?,
            };
            for figure in figures {
                println!("{figure}");
            }
        }
        Command::Render(args) => render(args)?,
        Command::Calibrate {
            task,
            seeds,
            scenarios,
        } => {
            let path = Scenarios::new(&scenarios).resolve(Kind::Task, &task)?;
            let task = robobo_sim::Task::from_path(&path)?;
            print!("{}", robobo_runner::calibrate(&task, seeds)?.markdown());
        }
        Command::Repro(args) => repro_cli::run_cli(&args, &code_version())?,
    }
    Ok(())
}

fn render(args: RenderArgs) -> anyhow::Result<()> {
    let scenarios = Scenarios::new(&args.scenarios);
    let task = match &args.task {
        Some(name) => Some(scenarios.resolve(Kind::Task, name)?),
        None => None,
    };
    let options = robobo_runner::RenderOptions {
        task,
        policy: match args.policy.as_str() {
            "random" => robobo_runner::Policy::Random,
            dir => robobo_runner::Policy::Trained(PathBuf::from(dir)),
        },
        seed: args.seed,
        out: args.out,
        size: args.size,
        max_steps: args.max_steps,
    };
    let summary = robobo_runner::render_episode(&options)?;
    let (value, name, unit) = summary.primary;
    println!(
        "{}: {} steps, {} frames, {}; {name} {value} {unit}",
        options.out.display(),
        summary.steps,
        summary.frames,
        if summary.terminated {
            "terminated"
        } else {
            "not terminated"
        },
    );
    Ok(())
}

/// `--jobs`, else SLURM_CPUS_PER_TASK (inside a SLURM job the node's cores are not all this job's), else
/// the number of cores.
fn jobs(requested: Option<usize>) -> usize {
    let slurm = || std::env::var("SLURM_CPUS_PER_TASK").ok()?.trim().parse().ok();
    requested
        .or_else(slurm)
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
}

fn absolute(path: &std::path::Path) -> anyhow::Result<PathBuf> {
    std::path::absolute(path).with_context(|| format!("{}: cannot make the path absolute", path.display()))
}

fn slurm(args: SlurmArgs) -> anyhow::Result<()> {
    let scenarios = Scenarios::new(&args.scenarios);
    let path = scenarios.resolve(Kind::Grid, &args.preset)?;
    let preset = grid::Preset::load(&path)?;
    let name = preset.name.clone();
    // Every file loads and every machine binds before anything is submitted.
    let validated = grid::validate(preset, &scenarios)?;
    let runs = grid::runs_of(&validated.preset).len();
    let (max_array_size, source) = match args.max_array_size {
        Some(n) => (n, "--max-array-size".to_string()),
        None => match grid::max_array_size_from_scontrol() {
            Some(n) => (n, "scontrol show config".to_string()),
            None => (
                grid::SLURM_DEFAULT_MAX_ARRAY_SIZE,
                "SLURM's default; scontrol did not answer, give --max-array-size".to_string(),
            ),
        },
    };
    let cpus = args.cpus;
    let options = grid::SlurmOptions {
        preset_name: name,
        preset: absolute(&path)?,
        scenarios: absolute(&args.scenarios)?,
        out: absolute(&args.out)?,
        binary: std::env::current_exe().context("cannot find this robobo-lab binary's path")?,
        runs,
        tasks: args.tasks.unwrap_or(runs.div_ceil(cpus.max(1))),
        throttle: args.throttle,
        partition: args.partition,
        time: args.time,
        cpus,
        max_array_size,
        max_array_size_source: source,
    };
    let scripts = grid::write_slurm_scripts(&options)?;
    println!(
        "grid {}: {} runs in {} slices, {} job array(s) (MaxArraySize {}, from {})",
        options.preset_name,
        runs,
        options.tasks,
        scripts.arrays.len(),
        options.max_array_size,
        options.max_array_size_source
    );
    for (script, part) in &scripts.arrays {
        println!(
            "slices {}-{}: {}",
            part.offset + 1,
            part.offset + part.len,
            script.display()
        );
    }
    println!("merge: {}", scripts.merge.display());
    if args.submit {
        let submitted = grid::submit_slurm(&scripts)?;
        for (id, (_, part)) in submitted.arrays.iter().zip(&scripts.arrays) {
            println!(
                "array job {id}: slices {}-{}",
                part.offset + 1,
                part.offset + part.len
            );
        }
        println!(
            "merge job {}: after {}",
            submitted.merge,
            submitted.arrays.join(", ")
        );
        println!(
            "report (when the merge job is done): {}",
            options.out.join("report.html").display()
        );
    } else {
        println!("submit by hand: sbatch --parsable on each slices script, then");
        println!(
            "  sbatch --dependency=afterok:<id>[:<id>...] {}",
            scripts.merge.display()
        );
    }
    Ok(())
}

fn run_grid(args: GridArgs) -> anyhow::Result<()> {
    let scenarios = Scenarios::new(&args.scenarios);
    let path = scenarios.resolve(Kind::Grid, &args.preset)?;
    let preset = grid::Preset::load(&path)?;
    let out = args
        .out
        .unwrap_or_else(|| PathBuf::from("runs").join(&preset.name));
    let shard = ShardSpec::resolve(args.shard, |name| std::env::var(name).ok())?;
    let options = GridOptions {
        out,
        shard,
        resume: args.resume,
        overwrite: args.overwrite,
        jobs: jobs(args.jobs),
        code: code_version(),
    };
    let validated = grid::validate(preset, &scenarios)?;
    let outcome = robobo_runner::run_grid_with_progress(&validated, &options)?;
    println!(
        "{} runs finished ({} now, {} kept from before); report: {}",
        outcome.results.len(),
        outcome.ran,
        outcome.kept,
        options.out.join("report.html").display()
    );
    Ok(())
}

/// `robobo-lab export`: the bundle, then the run's greedy evaluation beside it as `reference.json`.
fn export(run: &Path, out: &Path) -> anyhow::Result<()> {
    let exported = robobo_export::export(run, out, &code_version().to_string())?;
    let trace = grid::greedy_trace(run)?;
    robobo_export::write_reference(out, &trace)?;
    let steps: usize = trace.episodes.iter().map(|e| e.actions.len()).sum();
    println!(
        "exported {} into {}{}: manifest.json, policy.npz, robobo_policy.py, calibrate_robobo.py, task.ron, \
         machine.ron, reference.json ({} greedy episodes, {steps} steps)",
        exported.run,
        out.display(),
        if exported.tracks_phase {
            " (the policy observes the machine's phase: the manifest carries it)"
        } else {
            ""
        },
        trace.episodes.len()
    );
    Ok(())
}

fn train(args: TrainArgs) -> anyhow::Result<()> {
    let scenarios = Scenarios::new(&args.scenarios);
    let reward = grid::RewardVariant {
        machine: args.reward.clone(),
        phase_observation: args.phase_observation,
        counterfactual: false,
    };
    let preset = grid::Preset {
        name: "train".into(),
        path: PathBuf::from("(command line)"),
        file: grid::PresetFile {
            tasks: vec![args.task.clone()],
            rewards: vec![reward],
            seeds: 1,
            first_seed: args.seed,
            agent: args.agent.clone(),
            episodes: [(args.task.clone(), args.episodes)].into_iter().collect(),
            eval_episodes: args.eval_episodes,
            gifs: true,
            deployable: args.deployable,
            randomize: None,
        },
    };
    let validated = grid::validate(preset, &scenarios)?;
    let options = GridOptions {
        out: args.out.clone(),
        shard: Shard::WHOLE,
        resume: false,
        overwrite: args.overwrite,
        jobs: 1,
        code: code_version(),
    };
    let outcome = robobo_runner::run_grid_with_progress(&validated, &options)
        .with_context(|| format!("training into {}", args.out.display()))?;
    for result in &outcome.results {
        println!("{}", grid::describe(result));
    }
    Ok(())
}
