//! A reward machine for push home learned from labelled episodes, against RF3 (issue #29, part 5):
//! `robobo-lab repro learned-push-home`.
//!
//! 1. **Labels** ([`LABELS`]): four propositions defined once as boolean expressions over the
//!    simulator's signals, exactly RF3's guards without their dwell: `centred` (`red_center > 20`),
//!    `held` (`red_bottom && ir_front_c > 40`), `goal_seen` (green above 5% in any third) and
//!    `delivered`.
//! 2. **Teacher** ([`TEACHER`], `scenarios/rewards/learned/milestones.ron`): a sparse reward over the same
//!    signals, every guard a conjunction of the labels: +1 the first time the object is centred, +1 the
//!    first time it is then held, +1 the first time the goal is then seen while it is held, +10 and the
//!    end on delivery. The file's comment says why.
//! 3. **Episodes**: the policies of the grid [`SOURCES`] (RF3 with its phase observed, 4 seeds) trained
//!    (or resumed) by the grid runner, each played epsilon-greedily at every epsilon of [`EPSILONS`], plus
//!    uniformly random episodes; the signals at every step are recorded through the episode loop's
//!    `watch` hook, then labelled ([`reward_inference::Labeller`]) and paid by the teacher.
//! 4. **Inference**: [`reward_inference::infer`] with a state bound and a time limit; the machine is written
//!    over the labels (`learned_labels.ron`) and over the signals (`learned_push_home.ron`,
//!    [`reward_inference::Inferred::to_grounded_ron`]), and the study checks that the second steps
//!    exactly as the first over every recorded step.
//! 5. **States against RF3's phases**: RF3 traced over the same recorded signals (from the reset state,
//!    as in training); the steps counted by (learned state, RF3 phase), both at the step's start.
//! 6. **Training**: the grid [`COMPARISON`] (RF3 with its phase observed against the learned machine with
//!    its phase observed, the same agent, 20 seeds) with the learned machine just written in place of the
//!    committed `scenarios/rewards/learned/learned_push_home.ron`; the final greedy delivery rate of
//!    every seed compared by Welch's t and the F test at 99%, as seed 002's study reports them
//!    ([`crate::stats`]).
//!
//! Decisions where the issue is silent: the labels carry no dwell (a label is a property of one step; a
//! dwell is a machine's memory, which the inferred machine must find for itself or not at all); the
//! episodes are labelled from the recorded signals, so the labels and the teacher read the same values;
//! the comparison's agent and budget are those of `grids/reward_machines/push_home.ron` (the paper
//! agent, 250 episodes, 10 evaluation episodes), so its RF3 arm repeats that grid's RF3 + phase cell on
//! seeds 0-9.
//!
//! Everything is written into `--out` (default `runs/learned_push_home`): `learned_push_home.md` (the
//! report), `episodes.csv`, `contingency.csv`, `finals.csv`, `tests.csv`, `finals.png`, both machines, the two grids
//! (`sources/`, `compare/`, each with the runner's report and plots).

use std::fmt::Write as _;
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use agent::{Controller, Dqn, UniformRandom};
use rand::{Rng as _, SeedableRng};
use rand_chacha::ChaCha8Rng;
use reward_fsm::{Machine, SignalType};
use reward_inference::{Episode, Grounding, InferenceOptions, Inferred, Step};
use robobo_compose::{Kind, Scenarios, ShapedTask};
use robobo_runner::{
    CodeVersion, GridOptions, Preset, RunResult, Shard, collect_results, load_trained, run_dir,
};
use serde::Serialize;

use crate::error::{ReproError, table_head};
use crate::outputs::Outputs;
use crate::stats::{TestResult, f_test, mean, welch_t};

/// The labels: each a boolean expression over the simulator's signals, exactly one of RF3's guards
/// (`scenarios/rewards/state_machine.ron`) without its dwell.
pub const LABELS: [(&str, &str); 4] = [
    ("centred", "red_center > 20"),
    ("held", "red_bottom && ir_front_c > 40"),
    ("goal_seen", "max(green_left, green_center, green_right) > 5"),
    ("delivered", "delivered"),
];

/// The simulator's signals the labels read, with their types.
pub const LABEL_SIGNALS: [(&str, SignalType); 7] = [
    ("red_center", SignalType::Number),
    ("red_bottom", SignalType::Bool),
    ("ir_front_c", SignalType::Number),
    ("green_left", SignalType::Number),
    ("green_center", SignalType::Number),
    ("green_right", SignalType::Number),
    ("delivered", SignalType::Bool),
];

/// The teacher, by name under `scenarios/rewards/`.
pub const TEACHER: &str = "learned/milestones";
/// RF3, by name under `scenarios/rewards/`.
pub const RF3: &str = "state_machine";
/// The grid of the policies that play the episodes, by name under `scenarios/grids/`.
pub const SOURCES: &str = "learned/sources";
/// The comparison grid, by name under `scenarios/grids/`.
pub const COMPARISON: &str = "learned/push_home";
/// The machine the comparison grid names for the learned arm, replaced by the study's own.
pub const LEARNED_MACHINE: &str = "learned/learned_push_home";
/// The file name of the learned machine over the signals (its stem is the arm's label).
pub const LEARNED_FILE: &str = "learned_push_home.ron";
/// The epsilons at which every source policy plays.
pub const EPSILONS: [f64; 3] = [0.0, 0.1, 0.3];
/// The seeds of the recorded episodes start here: apart from training (`episode_seed`), evaluation and
/// probe seeds. A source policy of run seed s plays episode k at epsilon index i from
/// `ROLLOUT_SEED_BASE + 1000 s + 100 i + k` (k below 100); random episode k from
/// `ROLLOUT_SEED_BASE + 500 + k` (k below 500).
pub const ROLLOUT_SEED_BASE: u64 = 3_000_000_000;
/// The confidence of the tests.
pub const CONFIDENCE: f64 = 0.99;

/// `robobo-lab repro learned-push-home` options.
#[derive(Debug, Clone, clap::Args)]
pub struct LearnedPushHomeArgs {
    /// The output directory.
    #[arg(long, default_value = "runs/learned_push_home")]
    pub out: PathBuf,
    /// Where the grids, machines, tasks and agents are (else the built-in ones).
    #[arg(long, default_value = "scenarios")]
    pub scenarios: PathBuf,
    /// Recorded episodes per source policy and epsilon (at most 100, which keeps the seeds apart).
    #[arg(long, default_value_t = 100)]
    pub episodes_per_epsilon: u64,
    /// Recorded episodes of the uniformly random policy (at most 500).
    #[arg(long, default_value_t = 500)]
    pub random_episodes: u64,
    /// The comparison's seeds per arm (default: the preset's, 20).
    #[arg(long)]
    pub seeds: Option<u64>,
    /// Training episodes of every run of both grids (default: the presets').
    #[arg(long)]
    pub episodes: Option<u32>,
    /// The inference's state bound.
    #[arg(long, default_value_t = 8)]
    pub max_states: usize,
    /// The inference's time limit, in seconds.
    #[arg(long, default_value_t = 600.0)]
    pub time_limit: f64,
    /// Runs at once (one thread each).
    #[arg(long, default_value_t = 2)]
    pub jobs: usize,
    /// Delete earlier grids in `--out` and train again (by default finished runs of the same
    /// configuration are kept, so an interrupted study continues).
    #[arg(long)]
    pub overwrite: bool,
    /// Stop after the inference and the contingency table (no comparison grid).
    #[arg(long)]
    pub skip_training: bool,
}

/// One recorded episode: who played it, the signals at the reset and after every step, how it ended.
#[derive(Debug, Clone, PartialEq)]
pub struct Recording {
    /// `random`, or `<run id> eps <epsilon>`.
    pub policy: String,
    /// The epsilon (1 for the random policy).
    pub epsilon: f64,
    /// The episode's seed.
    pub seed: u64,
    /// The signals after the reset.
    pub reset: Vec<f64>,
    /// The signals after each step.
    pub rows: Vec<Vec<f64>>,
    /// Whether the task ended the episode (delivery) rather than its time limit.
    pub terminated: bool,
}

/// Epsilon-greedy over a trained DQN, with its own random stream (the agent's is untouched).
struct EpsilonGreedy<'a> {
    dqn: &'a mut Dqn,
    epsilon: f64,
    rng: ChaCha8Rng,
}

impl Controller for EpsilonGreedy<'_> {
    fn act(&mut self, observation: &[f32]) -> Result<usize, agent::Error> {
        // One draw per choice, whatever the outcome, keeps the stream aligned.
        if self.rng.random::<f64>() < self.epsilon {
            Ok(self.rng.random_range(0..self.dqn.num_actions()))
        } else {
            self.dqn.act_greedy(observation)
        }
    }
}

/// Plays one episode of `env` with `controller` and records its signals.
fn record<C: Controller>(
    env: &mut ShapedTask,
    seed: u64,
    controller: &mut C,
    policy: String,
    epsilon: f64,
) -> Result<Recording, ReproError> {
    let mut reset: Option<Vec<f64>> = None;
    let mut rows = Vec::new();
    let played = agent::play_episode(env, seed, controller, |env| {
        let signals = env.sim().signals().to_vec();
        if reset.is_none() {
            reset = Some(signals);
        } else {
            rows.push(signals);
        }
        ControlFlow::Continue(())
    })?;
    Ok(Recording {
        policy,
        epsilon,
        seed,
        reset: reset.unwrap_or_default(),
        rows,
        terminated: played.terminated,
    })
}

/// The grounding of [`LABELS`] over [`LABEL_SIGNALS`].
pub fn grounding() -> Result<Grounding, ReproError> {
    Ok(Grounding::new(&LABELS, &LABEL_SIGNALS)?)
}

/// The labels' names, in [`LABELS`]' order.
pub fn label_names() -> [&'static str; 4] {
    LABELS.map(|(l, _)| l)
}

/// Labels every recorded step and pays it with `teacher`: the episodes to infer from. The recordings'
/// signals are named `signal_names`. Errors if the teacher ends an episode where the task does not.
pub fn label_episodes<S: AsRef<str>>(
    recordings: &[Recording],
    signal_names: &[S],
    teacher: &Machine,
) -> Result<Vec<Episode>, ReproError> {
    let mut labeller = grounding()?.labeller(signal_names)?;
    let mut bound = teacher.bind(signal_names, 0.99)?;
    let mut episodes = Vec::with_capacity(recordings.len());
    for (e, recording) in recordings.iter().enumerate() {
        labeller.reset();
        bound.reset_with(&recording.reset)?;
        let mut steps = Vec::with_capacity(recording.rows.len());
        for (s, row) in recording.rows.iter().enumerate() {
            let labels: Vec<&str> = labeller.labels(row)?;
            let outcome = bound.step(row)?;
            let terminated = recording.terminated && s + 1 == recording.rows.len();
            if outcome.terminated() != terminated {
                return Err(ReproError::Options(format!(
                    "recorded episode {e} ({}, seed {}), step {s}: the teacher {} the episode and the task {}",
                    recording.policy,
                    recording.seed,
                    if outcome.terminated() {
                        "ends"
                    } else {
                        "does not end"
                    },
                    if terminated { "does" } else { "does not" }
                )));
            }
            let mut step = Step::new(&labels, outcome.reward);
            step.terminated = terminated;
            steps.push(step);
        }
        episodes.push(Episode::new(steps));
    }
    Ok(episodes)
}

/// Steps counted by (learned state, RF3 phase), both at the step's start.
#[derive(Debug, Clone, PartialEq)]
pub struct Contingency {
    /// The learned machine's phases.
    pub learned: Vec<String>,
    /// RF3's phases.
    pub rf3: Vec<String>,
    /// `steps[learned][rf3]`.
    pub steps: Vec<Vec<u64>>,
}

/// Traces the learned machine over the labels and RF3 and the grounded machine over the signals of
/// every recorded step; counts the steps by (learned state, RF3 phase). Errors if the grounded machine
/// ever steps otherwise than the learned one over the labels, or either pays otherwise than the
/// episode says.
pub fn contingency<S: AsRef<str>>(
    recordings: &[Recording],
    episodes: &[Episode],
    signal_names: &[S],
    learned: &Machine,
    grounded: &Machine,
    rf3: &Machine,
) -> Result<Contingency, ReproError> {
    let labels = label_names();
    let mut over_labels = learned.bind(&labels, 0.99)?;
    let mut over_signals = grounded.bind(signal_names, 0.99)?;
    let mut reference = rf3.bind(signal_names, 0.99)?;
    let mut table = Contingency {
        learned: learned.phase_names().map(str::to_string).collect(),
        rf3: rf3.phase_names().map(str::to_string).collect(),
        steps: vec![vec![0; rf3.num_phases()]; learned.num_phases()],
    };
    let mut values = [0.0; 4];
    for (e, (recording, episode)) in recordings.iter().zip(episodes).enumerate() {
        over_labels.reset();
        over_signals.reset_with(&recording.reset)?;
        reference.reset_with(&recording.reset)?;
        for (s, (row, step)) in recording.rows.iter().zip(&episode.steps).enumerate() {
            for (v, label) in values.iter_mut().zip(labels) {
                *v = f64::from(u8::from(step.labels.iter().any(|l| l == label)));
            }
            let l = over_labels.step(&values)?;
            let l = (l.phase, l.next_phase, l.reward, l.terminated());
            let g = over_signals.step(row)?;
            let g = (g.phase, g.next_phase, g.reward, g.terminated());
            if l != g || (l.2, l.3) != (step.reward, step.terminated) {
                return Err(ReproError::Options(format!(
                    "recorded episode {e}, step {s}: the learned machine over the labels gives (phase, next, \
                     reward, terminated) {l:?}, over the signals {g:?}, the episode ({}, {})",
                    step.reward, step.terminated
                )));
            }
            let phase = reference.step(row)?.phase;
            table.steps[l.0][phase] += 1;
        }
    }
    Ok(table)
}

/// One arm of the comparison: the final greedy task metric of every seed.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Arm {
    /// The reward variant's label.
    pub reward: String,
    /// The seeds, ascending.
    pub seeds: Vec<u64>,
    /// Each seed's final task metric (the mean over its evaluation episodes).
    pub finals: Vec<f64>,
    /// The runs' summed wall time (one thread each): CPU-seconds.
    pub cpu_s: f64,
}

impl Arm {
    fn of(reward: &str, results: &[RunResult]) -> Arm {
        let mut runs: Vec<&RunResult> = results.iter().filter(|r| r.reward == reward).collect();
        runs.sort_by_key(|r| r.seed);
        Arm {
            reward: reward.to_string(),
            seeds: runs.iter().map(|r| r.seed).collect(),
            finals: runs.iter().map(|r| r.final_metric).collect(),
            cpu_s: runs.iter().map(|r| r.wall_s).sum(),
        }
    }

    /// The median final metric (NaN without runs).
    pub fn median(&self) -> f64 {
        let mut sorted = self.finals.clone();
        sorted.sort_by(f64::total_cmp);
        robobo_report::median(&sorted).unwrap_or(f64::NAN)
    }
}

/// The two arms and the tests (learned against RF3).
#[derive(Debug, Clone, PartialEq)]
pub struct Comparison {
    /// The task metric's name.
    pub metric: String,
    /// The learned machine with its phase observed.
    pub learned: Arm,
    /// RF3 with its phase observed.
    pub rf3: Arm,
    /// Welch's t test of equal means (learned minus RF3).
    pub t: TestResult,
    /// The F test of equal variances (learned over RF3).
    pub f: TestResult,
}

/// Compares the learned arm and RF3's in the finished runs `results`.
pub fn compare(results: &[RunResult], learned: &str, rf3: &str) -> Result<Comparison, ReproError> {
    let (learned, rf3) = (Arm::of(learned, results), Arm::of(rf3, results));
    for arm in [&learned, &rf3] {
        if arm.finals.len() < 2 {
            return Err(ReproError::Options(format!(
                "reward {}: {} finished runs, the tests need at least 2",
                arm.reward,
                arm.finals.len()
            )));
        }
    }
    Ok(Comparison {
        metric: results.first().map(|r| r.metric.clone()).unwrap_or_default(),
        t: welch_t(&learned.finals, &rf3.finals),
        f: f_test(&learned.finals, &rf3.finals),
        learned,
        rf3,
    })
}

/// What the study found.
#[derive(Debug, Clone)]
pub struct Study {
    /// The recorded episodes.
    pub recordings: Vec<Recording>,
    /// Their labels and rewards.
    pub episodes: Vec<Episode>,
    /// The inferred machine.
    pub inferred: Inferred,
    /// The learned machine over the signals (RON).
    pub grounded: String,
    /// Seconds of the inference.
    pub inference_s: f64,
    /// Seconds of recording and labelling.
    pub recording_s: f64,
    /// The source grid's CPU-seconds.
    pub sources_cpu_s: f64,
    /// The contingency against RF3.
    pub contingency: Contingency,
    /// The comparison, unless skipped.
    pub comparison: Option<Comparison>,
    /// The files written.
    pub files: Vec<PathBuf>,
}

fn bad(message: String) -> ReproError {
    ReproError::Options(format!("repro learned-push-home: {message}"))
}

fn load_preset(
    scenarios: &Scenarios,
    name: &str,
    seeds: Option<u64>,
    episodes: Option<u32>,
) -> Result<Preset, ReproError> {
    let mut preset = Preset::load(
        &scenarios
            .resolve(Kind::Grid, name)
            .map_err(robobo_runner::Error::from)?,
    )?;
    if let Some(seeds) = seeds {
        if !(2..=robobo_runner::MAX_SEEDS).contains(&seeds) {
            return Err(bad(format!(
                "--seeds must be in 2..={} (got {seeds})",
                robobo_runner::MAX_SEEDS
            )));
        }
        preset.file.seeds = seeds;
    }
    if let Some(episodes) = episodes {
        if !(1..=robobo_runner::MAX_EPISODES).contains(&episodes) {
            return Err(bad(format!(
                "--episodes must be in 1..={} (got {episodes})",
                robobo_runner::MAX_EPISODES
            )));
        }
        for count in preset.file.episodes.values_mut() {
            *count = episodes;
        }
    }
    Ok(preset)
}

fn grid_options(args: &LearnedPushHomeArgs, out: PathBuf, code: &CodeVersion) -> GridOptions {
    GridOptions {
        out,
        shard: Shard::WHOLE,
        resume: !args.overwrite,
        overwrite: args.overwrite,
        jobs: args.jobs,
        code: code.clone(),
    }
}

fn load_machine(scenarios: &Scenarios, name: &str) -> Result<Machine, ReproError> {
    let path = scenarios
        .resolve(Kind::Reward, name)
        .map_err(robobo_runner::Error::from)?;
    Ok(Machine::from_path(&path)?)
}

/// Plays and records every source policy at every epsilon, then the random episodes.
fn record_all(
    args: &LearnedPushHomeArgs,
    sources: &[RunResult],
    sources_out: &Path,
    scenarios: &Scenarios,
    teacher: &Machine,
) -> Result<Vec<Recording>, ReproError> {
    let mut recordings = Vec::new();
    let mut task = None;
    for source in sources {
        let mut trained = load_trained(&run_dir(sources_out, &source.id))?;
        for (i, &epsilon) in EPSILONS.iter().enumerate() {
            for k in 0..args.episodes_per_epsilon {
                let seed = ROLLOUT_SEED_BASE + 1000 * source.seed + 100 * i as u64 + k;
                let mut controller = EpsilonGreedy {
                    dqn: &mut trained.dqn,
                    epsilon,
                    rng: ChaCha8Rng::seed_from_u64(seed),
                };
                let policy = format!("{} eps {epsilon}", source.id);
                recordings.push(record(&mut trained.env, seed, &mut controller, policy, epsilon)?);
            }
        }
        task.get_or_insert(trained.task);
    }
    let task = match task {
        Some(task) => task,
        None => {
            let path = scenarios
                .resolve(Kind::Task, "push_home")
                .map_err(robobo_runner::Error::from)?;
            robobo_sim::Task::from_path(&path)?
        }
    };
    let mut env = ShapedTask::new(&task, teacher, 0.99, false)?;
    for k in 0..args.random_episodes {
        let seed = ROLLOUT_SEED_BASE + 500 + k;
        let mut random = UniformRandom::new(agent::Environment::num_actions(&env), seed);
        recordings.push(record(&mut env, seed, &mut random, "random".to_string(), 1.0)?);
    }
    Ok(recordings)
}

/// Runs the study (see the module's documentation) and writes its files into `args.out`.
pub fn run_study(args: &LearnedPushHomeArgs, code: &CodeVersion) -> Result<Study, ReproError> {
    if args.episodes_per_epsilon > 100 || args.random_episodes > 500 {
        return Err(bad(format!(
            "--episodes-per-epsilon must be at most 100 and --random-episodes at most 500 (got {} and {})",
            args.episodes_per_epsilon, args.random_episodes
        )));
    }
    if !(args.time_limit.is_finite() && args.time_limit > 0.0) {
        return Err(bad(format!(
            "--time-limit must be a positive number of seconds (got {})",
            args.time_limit
        )));
    }
    let scenarios = Scenarios::new(&args.scenarios);
    std::fs::create_dir_all(&args.out).map_err(|cause| ReproError::Io {
        path: args.out.clone(),
        cause,
    })?;
    let teacher = load_machine(&scenarios, TEACHER)?;
    let rf3 = load_machine(&scenarios, RF3)?;

    // The source policies.
    let sources =
        robobo_runner::validate(load_preset(&scenarios, SOURCES, None, args.episodes)?, &scenarios)?;
    let sources_out = args.out.join("sources");
    let outcome =
        robobo_runner::run_grid_with_progress(&sources, &grid_options(args, sources_out.clone(), code))?;
    robobo_runner::write_report(&sources_out, &outcome.results)?;
    let sources_cpu_s = outcome.results.iter().map(|r| r.wall_s).sum();

    // The episodes.
    let recording = Instant::now();
    let recordings = record_all(args, &outcome.results, &sources_out, &scenarios, &teacher)?;
    let names = robobo_sim::SIGNAL_NAMES;
    let episodes = label_episodes(&recordings, &names, &teacher)?;
    let recording_s = recording.elapsed().as_secs_f64();

    // The machine.
    let inferring = Instant::now();
    let options = InferenceOptions {
        max_states: args.max_states,
        time_limit: Some(Duration::from_secs_f64(args.time_limit)),
        ..InferenceOptions::default()
    };
    let inferred = reward_inference::infer(&episodes, &label_names(), &options)?;
    let inference_s = inferring.elapsed().as_secs_f64();
    let header = format!(
        "push home's machine inferred from {} episodes ({} steps) labelled with centred, held, goal_seen and\n\
         delivered and paid by scenarios/rewards/learned/milestones.ron: {} states. Written by\n\
         `robobo-lab repro learned-push-home` (crates/robobo-repro/src/learned_push_home.rs), each label\n\
         as its expression over the simulator's signals:\n{}",
        episodes.len(),
        episodes.iter().map(|e| e.steps.len()).sum::<usize>(),
        inferred.states(),
        LABELS
            .iter()
            .map(|(l, e)| format!("  {l} = {e}"))
            .collect::<Vec<_>>()
            .join("\n")
    );
    let grounded = inferred.to_grounded_ron(&grounding()?, "learned_push_home", &header)?;
    let grounded_machine = Machine::from_ron_str(&grounded, LEARNED_FILE)?;
    let contingency = contingency(
        &recordings,
        &episodes,
        &names,
        inferred.machine(),
        &grounded_machine,
        &rf3,
    )?;
    let learned_path = args.out.join(LEARNED_FILE);
    let mut out = Outputs::new(&args.out)?;
    out.write(LEARNED_FILE, grounded.as_bytes())?;
    out.write("learned_labels.ron", inferred.to_ron().as_bytes())?;
    out.csv("episodes.csv", &episode_rows(&recordings, &episodes))?;
    out.write("contingency.csv", contingency_csv(&contingency).as_bytes())?;

    // The comparison.
    let comparison = if args.skip_training {
        None
    } else {
        let mut preset = load_preset(&scenarios, COMPARISON, args.seeds, args.episodes)?;
        let variant = preset
            .file
            .rewards
            .iter_mut()
            .find(|r| r.machine == LEARNED_MACHINE)
            .ok_or_else(|| {
                bad(format!(
                    "grid {COMPARISON} has no reward variant of machine {LEARNED_MACHINE:?} to replace with the learned one"
                ))
            })?;
        variant.machine = learned_path.display().to_string();
        let learned_label = variant.label();
        let rf3_label = preset
            .file
            .rewards
            .iter()
            .find(|r| r.machine == RF3)
            .map(|r| r.label())
            .ok_or_else(|| {
                bad(format!(
                    "grid {COMPARISON} has no reward variant of machine {RF3:?}"
                ))
            })?;
        let grid = robobo_runner::validate(preset, &scenarios)?;
        let compare_out = args.out.join("compare");
        let outcome =
            robobo_runner::run_grid_with_progress(&grid, &grid_options(args, compare_out.clone(), code))?;
        robobo_runner::write_report(
            &compare_out,
            &collect_results(std::slice::from_ref(&compare_out))?,
        )?;
        let comparison = compare(&outcome.results, &learned_label, &rf3_label)?;
        out.csv("finals.csv", &final_rows(&comparison))?;
        out.csv("tests.csv", &test_rows(&comparison))?;
        plot_finals(&out.add("finals.png"), &comparison)?;
        Some(comparison)
    };
    let mut study = Study {
        recordings,
        episodes,
        inferred,
        grounded,
        inference_s,
        recording_s,
        sources_cpu_s,
        contingency,
        comparison,
        files: Vec::new(),
    };
    out.write("learned_push_home.md", markdown(&study).as_bytes())?;
    study.files = out.into_files();
    Ok(study)
}

/// `finals.png`: every seed's final task metric per arm (points spread by seed), with the median as a
/// bar.
fn plot_finals(path: &Path, c: &Comparison) -> Result<(), ReproError> {
    use plotters::prelude::*;
    use robobo_report::{FONT_FAMILY, PlotArea, render_png};
    let arms = [
        (&c.learned, RGBColor(214, 96, 20)),
        (&c.rf3, RGBColor(31, 119, 180)),
    ];
    let top = arms
        .iter()
        .flat_map(|(a, _)| a.finals.iter().copied())
        .filter(|v| v.is_finite())
        .fold(1.0f64, f64::max);
    Ok(render_png(path, (640, 420), |root: &PlotArea<'_>| {
        root.fill(&WHITE)?;
        let mut chart = ChartBuilder::on(root)
            .caption(
                format!("push home: final greedy {} per seed (bar: median)", c.metric),
                (FONT_FAMILY, 18),
            )
            .margin(12)
            .x_label_area_size(36)
            .y_label_area_size(48)
            .build_cartesian_2d(-0.5f64..1.5f64, 0.0..top * 1.05)?;
        chart
            .configure_mesh()
            .x_labels(2)
            .x_label_formatter(&|x| match x.round() as i64 {
                0 => c.learned.reward.clone(),
                1 => c.rf3.reward.clone(),
                _ => String::new(),
            })
            .y_desc(c.metric.as_str())
            .label_style((FONT_FAMILY, 12))
            .light_line_style(RGBColor(238, 238, 238))
            .draw()?;
        for (i, (arm, colour)) in arms.iter().enumerate() {
            let n = arm.finals.len().max(1) as f64;
            chart.draw_series(arm.finals.iter().enumerate().map(|(k, &v)| {
                let x = i as f64 - 0.3 + 0.6 * (k as f64 + 0.5) / n;
                Circle::new((x, v), 4, colour.filled())
            }))?;
            let m = arm.median();
            chart.draw_series(std::iter::once(PathElement::new(
                vec![(i as f64 - 0.35, m), (i as f64 + 0.35, m)],
                BLACK.stroke_width(2),
            )))?;
        }
        Ok(())
    })?)
}

/// A row of `episodes.csv`: one recorded episode.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EpisodeRow {
    /// Its index.
    pub episode: usize,
    /// Who played it.
    pub policy: String,
    /// The epsilon.
    pub epsilon: f64,
    /// Its seed.
    pub seed: u64,
    /// Its steps.
    pub steps: usize,
    /// The teacher's return.
    pub teacher_return: f64,
    /// Steps on which each label held, in [`LABELS`]' order.
    pub centred_steps: usize,
    /// See `centred_steps`.
    pub held_steps: usize,
    /// See `centred_steps`.
    pub goal_seen_steps: usize,
    /// Whether it was delivered.
    pub delivered: bool,
}

/// The rows of `episodes.csv`.
pub fn episode_rows(recordings: &[Recording], episodes: &[Episode]) -> Vec<EpisodeRow> {
    recordings
        .iter()
        .zip(episodes)
        .enumerate()
        .map(|(i, (r, e))| {
            let count = |label: &str| {
                e.steps
                    .iter()
                    .filter(|s| s.labels.iter().any(|l| l == label))
                    .count()
            };
            EpisodeRow {
                episode: i,
                policy: r.policy.clone(),
                epsilon: r.epsilon,
                seed: r.seed,
                steps: e.steps.len(),
                teacher_return: e.steps.iter().map(|s| s.reward).sum(),
                centred_steps: count("centred"),
                held_steps: count("held"),
                goal_seen_steps: count("goal_seen"),
                delivered: r.terminated,
            }
        })
        .collect()
}

fn contingency_csv(c: &Contingency) -> String {
    let mut out = format!("learned_state,{}\n", c.rf3.join(","));
    for (name, row) in c.learned.iter().zip(&c.steps) {
        let cells: Vec<String> = row.iter().map(u64::to_string).collect();
        let _ = writeln!(out, "{name},{}", cells.join(","));
    }
    out
}

/// A row of `finals.csv`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FinalRow {
    /// The reward variant.
    pub reward: String,
    /// The seed.
    pub seed: u64,
    /// The final greedy task metric.
    pub metric: f64,
}

fn final_rows(c: &Comparison) -> Vec<FinalRow> {
    [&c.learned, &c.rf3]
        .iter()
        .flat_map(|arm| {
            arm.seeds
                .iter()
                .zip(&arm.finals)
                .map(|(&seed, &metric)| FinalRow {
                    reward: arm.reward.clone(),
                    seed,
                    metric,
                })
        })
        .collect()
}

/// A row of `tests.csv`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TestRow {
    /// `welch_t` or `f`.
    pub test: &'static str,
    /// t or F.
    pub statistic: f64,
    /// Degrees of freedom.
    pub df1: f64,
    /// The F test's denominator degrees of freedom (0 for t).
    pub df2: f64,
    /// The two-sided p-value.
    pub p_value: f64,
    /// Whether significant at [`CONFIDENCE`].
    pub significant_99: bool,
}

fn test_rows(c: &Comparison) -> Vec<TestRow> {
    [("welch_t", c.t), ("f", c.f)]
        .into_iter()
        .map(|(test, r)| TestRow {
            test,
            statistic: r.statistic,
            df1: r.df1,
            df2: r.df2,
            p_value: r.p_value,
            significant_99: r.significant(CONFIDENCE),
        })
        .collect()
}

/// The report as Markdown.
pub fn markdown(study: &Study) -> String {
    let mut md =
        String::from("# Push home: a reward machine learned from milestone episodes, against RF3\n\n");
    let steps: usize = study.episodes.iter().map(|e| e.steps.len()).sum();
    let delivered = study.recordings.iter().filter(|r| r.terminated).count();
    let _ = writeln!(
        md,
        "Episodes: {} ({steps} steps, {delivered} delivered), recorded and labelled in {:.1} s; the source \
         policies' grid took {:.1} CPU-seconds.\n",
        study.episodes.len(),
        study.recording_s,
        study.sources_cpu_s
    );
    md.push_str("Labels (RF3's guards without dwell):\n\n");
    for (label, expr) in LABELS {
        let _ = writeln!(md, "- `{label}` = `{expr}`");
    }
    let attempts: Vec<String> = study
        .inferred
        .attempts()
        .iter()
        .map(|a| {
            format!(
                "{} ({})",
                a.states,
                match a.satisfiable {
                    Some(true) => "sat",
                    Some(false) => "unsat",
                    None => "stopped",
                }
            )
        })
        .collect();
    let _ = writeln!(
        md,
        "\nInferred machine: **{} states** in {:.1} s (sizes tried: {}); `learned_labels.ron` over the \
         labels, `{LEARNED_FILE}` over the signals (checked to step exactly as the first over every \
         recorded step).\n",
        study.inferred.states(),
        study.inference_s,
        attempts.join(", ")
    );
    md.push_str("Steps by learned state (rows) and RF3 phase (columns), both at the step's start:\n\n");
    let c = &study.contingency;
    table_head(&mut md, &format!("learned state | {} | all", c.rf3.join(" | ")));
    for (name, row) in c.learned.iter().zip(&c.steps) {
        let cells: Vec<String> = row.iter().map(u64::to_string).collect();
        let _ = writeln!(
            md,
            "| {name} | {} | {} |",
            cells.join(" | "),
            row.iter().sum::<u64>()
        );
    }
    if let Some(cmp) = &study.comparison {
        let _ = writeln!(
            md,
            "\nTraining (`compare/`): final greedy {} of every seed, both with the phase observed \
             (`finals.png`; learning curves in `compare/plots/`):\n",
            cmp.metric
        );
        table_head(
            &mut md,
            "reward | seeds | median | mean | CPU-seconds | every seed, ascending",
        );
        for arm in [&cmp.learned, &cmp.rf3] {
            let mut sorted = arm.finals.clone();
            sorted.sort_by(f64::total_cmp);
            let values: Vec<String> = sorted.iter().map(|v| format!("{v:.2}")).collect();
            let _ = writeln!(
                md,
                "| {} | {} | {:.2} | {:.3} | {:.0} | {} |",
                arm.reward,
                arm.finals.len(),
                arm.median(),
                mean(&arm.finals),
                arm.cpu_s,
                values.join(" ")
            );
        }
        let _ = writeln!(
            md,
            "\nWelch's t (learned - RF3) = {:.3}, df {:.1}, p = {:.4} ({} at 99%); F (learned / RF3) = {:.3}, \
             df ({}, {}), p = {:.4} ({} at 99%).",
            cmp.t.statistic,
            cmp.t.df1,
            cmp.t.p_value,
            cmp.t.verdict(CONFIDENCE),
            cmp.f.statistic,
            cmp.f.df1,
            cmp.f.df2,
            cmp.f.p_value,
            cmp.f.verdict(CONFIDENCE),
        );
    }
    md
}

/// Runs the command and prints what it found and where its files are.
pub fn run_cli(args: &LearnedPushHomeArgs, code: &CodeVersion) -> Result<(), ReproError> {
    let study = run_study(args, code)?;
    println!(
        "inferred {} states from {} episodes in {:.1} s",
        study.inferred.states(),
        study.episodes.len(),
        study.inference_s
    );
    if let Some(c) = &study.comparison {
        println!(
            "{}: median {:.2} (learned) vs {:.2} (RF3); Welch p {:.4}, F p {:.4}",
            c.metric,
            c.learned.median(),
            c.rf3.median(),
            c.t.p_value,
            c.f.p_value
        );
    }
    for path in &study.files {
        println!("wrote {}", path.display());
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scenarios() -> Scenarios {
        Scenarios::new(Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios"))
    }

    #[test]
    fn the_labels_are_rf3s_guards() {
        let path = scenarios().resolve(Kind::Reward, RF3).unwrap();
        let text = std::fs::read_to_string(path).unwrap();
        // Centred (with its dwell in RF3), in the pusher, goal seen: each a guard of RF3's file.
        assert!(text.contains(r#"when: "red_center > 20", dwell: 2"#));
        assert!(text.contains(r#"when: "red_bottom && ir_front_c > 40""#));
        assert!(text.contains(r#"when: "max(green_left, green_center, green_right) > 5""#));
        assert!(text.contains(r#"when: "delivered""#));
        for (_, expr) in &LABELS[..3] {
            assert!(text.contains(&format!("when: \"{expr}\"")), "{expr}");
        }
        // Every signal the labels read is the simulator's.
        for (signal, _) in LABEL_SIGNALS {
            assert!(robobo_sim::SIGNAL_NAMES.contains(&signal), "{signal}");
        }
    }

    /// The teacher in terms of the labels, by hand: milestones in order, +1 each, +10 on delivery.
    fn milestones(labels: &[Vec<String>]) -> Vec<f64> {
        let has = |step: &Vec<String>, l: &str| step.iter().any(|s| s == l);
        let mut reached = 0;
        labels
            .iter()
            .map(|step| {
                if has(step, "delivered") {
                    return 10.0;
                }
                let next = match reached {
                    0 => has(step, "centred"),
                    1 => has(step, "held"),
                    2 => has(step, "held") && has(step, "goal_seen"),
                    _ => false,
                };
                if next {
                    reached += 1;
                    1.0
                } else {
                    0.0
                }
            })
            .collect()
    }

    #[test]
    fn the_teacher_pays_the_milestones_of_the_labels() {
        let s = scenarios();
        let teacher = load_machine(&s, TEACHER).unwrap();
        let task = robobo_sim::Task::from_path(s.resolve(Kind::Task, "push_home").unwrap()).unwrap();
        let mut env = ShapedTask::new(&task, &teacher, 0.99, false).unwrap();
        // A policy that drives forward most of the time pushes the block now and then.
        let mut recordings = Vec::new();
        for seed in 0..6 {
            let mut random = UniformRandom::new(3, seed);
            recordings.push(record(&mut env, seed, &mut random, "random".into(), 1.0).unwrap());
        }
        let episodes = label_episodes(&recordings, &robobo_sim::SIGNAL_NAMES, &teacher).unwrap();
        let mut paid = 0.0;
        for (recording, episode) in recordings.iter().zip(&episodes) {
            assert_eq!(episode.steps.len(), recording.rows.len());
            let labels: Vec<Vec<String>> = episode.steps.iter().map(|s| s.labels.clone()).collect();
            let rewards: Vec<f64> = episode.steps.iter().map(|s| s.reward).collect();
            assert_eq!(rewards, milestones(&labels));
            paid += rewards.iter().sum::<f64>();
        }
        // Random driving centres the block in view: some milestone is paid.
        assert!(paid >= 1.0, "{paid}");
        // Same seeds, same recordings.
        let mut random = UniformRandom::new(3, 0);
        let again = record(&mut env, 0, &mut random, "random".into(), 1.0).unwrap();
        assert_eq!(again, recordings[0]);
    }

    #[test]
    fn the_comparison_tests_the_finals() {
        let result = |reward: &str, seed: u64, final_metric: f64| RunResult {
            id: format!("push_home__{reward}__s{seed}"),
            task: "push_home".into(),
            reward: reward.into(),
            seed,
            metric: "delivered".into(),
            metric_unit: "0/1".into(),
            training_metric: Vec::new(),
            final_metric,
            eval_collisions: 0.0,
            eval_metric: Vec::new(),
            eval_collisions_per_episode: Vec::new(),
            eval_steps_to_deliver: Vec::new(),
            episodes: 1,
            total_steps: 1,
            wall_s: 2.0,
            can_deliver: true,
            time: None,
            max_q: Vec::new(),
            secondary_metric: None,
            eval_secondary: Vec::new(),
        };
        // R: t.test(c(1,2,3,4,5), c(2,4,6,8,10)): t = -1.8974, p = 0.1075.
        let mut results: Vec<RunResult> = (0..5).map(|s| result("a", s, 1.0 + s as f64)).collect();
        results.extend((0..5).map(|s| result("b", 4 - s, 10.0 - 2.0 * s as f64)));
        let c = compare(&results, "a", "b").unwrap();
        assert_eq!(c.rf3.seeds, [0, 1, 2, 3, 4]);
        assert_eq!(c.rf3.finals, [2.0, 4.0, 6.0, 8.0, 10.0]);
        assert_eq!(
            (c.learned.median(), c.rf3.median(), c.rf3.cpu_s),
            (3.0, 6.0, 10.0)
        );
        assert!((c.t.statistic + 1.897_366_6).abs() < 1e-6 && (c.t.p_value - 0.1075).abs() < 1e-3);
        assert!((c.f.statistic - 0.25).abs() < 1e-12 && (c.f.p_value - 0.2080).abs() < 1e-3);
        assert!(compare(&results[..5], "a", "b").is_err());
    }
}
