//! The `robobo-lab` command line.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::{Parser, Subcommand, ValueEnum};
use robobo_lab::grid::{self, GridOptions, Shard};
use robobo_lab::scenarios::Scenarios;

/// Reward-shaping research on a simulated Robobo.
#[derive(Debug, Parser)]
#[command(name = "robobo-lab", version, about)]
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
    Merge {
        /// Where the merged grid is written.
        #[arg(long)]
        out: PathBuf,
        /// The slices' output directories.
        #[arg(required = true)]
        slices: Vec<PathBuf>,
    },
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
    /// Regenerate a source paper's study: `robobo-lab repro seed000` (tables, tests and plots).
    Repro(robobo_lab::repro::ReproArgs),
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
    /// Run slice K of N of the grid (for a cluster's job array); join the slices with `merge`.
    #[arg(long, default_value = "1/1")]
    shard: Shard,
    /// Runs at once, one thread each; default: the number of cores.
    #[arg(long)]
    jobs: Option<usize>,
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
        Command::Eval { run, episodes } => {
            let report = grid::evaluate_run_dir(&run, episodes)?;
            println!("{report}");
        }
        Command::Merge { out, slices } => {
            let results = grid::merge(&slices, &out)?;
            println!("merged {} runs into {}", results.len(), out.display());
            println!("report: {}", out.join("report.html").display());
        }
        Command::Check { file } => {
            let report = robobo_lab::machine_cli::check(&file)?;
            for warning in &report.warnings {
                eprintln!("{warning}");
            }
            println!("{}", report.summary);
        }
        Command::Dot { file } => print!("{}", robobo_lab::machine_cli::dot(&file)?),
        Command::ImportRm {
            file,
            semantics,
            automatic_shaping,
        } => {
            let options = reward_fsm::ImportOptions {
                semantics: match semantics {
                    SemanticsArg::Reference => reward_fsm::Semantics::Reference,
                    SemanticsArg::AsCommented => reward_fsm::Semantics::AsCommented,
                },
                automatic_shaping,
            };
            print!("{}", robobo_lab::machine_cli::import_rm(&file, &options)?);
        }
        Command::Trace {
            machine,
            signals,
            out,
            reset_on,
            gamma,
        } => {
            let options = robobo_lab::machine_cli::TraceOptions { reset_on, gamma };
            let csv = robobo_lab::machine_cli::trace(&machine, &signals, &options)?;
            match out {
                Some(path) => robobo_lab::report::write_atomic(&path, &csv)?,
                None => {
                    use std::io::Write as _;
                    std::io::stdout().write_all(&csv)?;
                }
            }
        }
        Command::Bench { target, runs } => {
            let figures = match target {
                BenchTarget::Fsm => robobo_lab::bench::fsm::run(runs)?,
                BenchTarget::Sim => robobo_lab::bench::sim::run(runs)?,
                BenchTarget::Agent => robobo_lab::bench::agent::run(runs)?,
            };
            for figure in figures {
                println!("{figure}");
            }
        }
        Command::Render(args) => render(args)?,
        Command::Repro(args) => robobo_lab::repro::run_cli(&args)?,
    }
    Ok(())
}

fn render(args: RenderArgs) -> anyhow::Result<()> {
    let scenarios = Scenarios::new(&args.scenarios);
    let task = match &args.task {
        Some(name) => Some(scenarios.resolve(robobo_lab::scenarios::Kind::Task, name)?),
        None => None,
    };
    let options = robobo_lab::render::RenderOptions {
        task,
        policy: match args.policy.as_str() {
            "random" => robobo_lab::render::Policy::Random,
            dir => robobo_lab::render::Policy::Trained(PathBuf::from(dir)),
        },
        seed: args.seed,
        out: args.out,
        size: args.size,
        max_steps: args.max_steps,
    };
    let summary = robobo_lab::render::render_episode(&options)?;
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

fn jobs(requested: Option<usize>) -> usize {
    requested.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
}

fn run_grid(args: GridArgs) -> anyhow::Result<()> {
    let scenarios = Scenarios::new(&args.scenarios);
    let path = scenarios.resolve(robobo_lab::scenarios::Kind::Grid, &args.preset)?;
    let preset = grid::Preset::load(&path)?;
    let out = args
        .out
        .unwrap_or_else(|| PathBuf::from("runs").join(&preset.name));
    let options = GridOptions {
        out,
        shard: args.shard,
        resume: args.resume,
        overwrite: args.overwrite,
        jobs: jobs(args.jobs),
    };
    let validated = grid::validate(preset, &scenarios)?;
    let outcome = robobo_lab::progress::run_grid_with_progress(&validated, &options)?;
    println!(
        "{} runs finished ({} now, {} kept from before); report: {}",
        outcome.results.len(),
        outcome.ran,
        outcome.kept,
        options.out.join("report.html").display()
    );
    Ok(())
}

fn train(args: TrainArgs) -> anyhow::Result<()> {
    let scenarios = Scenarios::new(&args.scenarios);
    let reward = grid::RewardVariant {
        machine: args.reward.clone(),
        phase_observation: args.phase_observation,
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
        },
    };
    let validated = grid::validate(preset, &scenarios)?;
    let options = GridOptions {
        out: args.out.clone(),
        shard: Shard::WHOLE,
        resume: false,
        overwrite: args.overwrite,
        jobs: 1,
    };
    let outcome = robobo_lab::progress::run_grid_with_progress(&validated, &options)
        .with_context(|| format!("training into {}", args.out.display()))?;
    for result in &outcome.results {
        println!("{}", grid::describe(result));
    }
    Ok(())
}
