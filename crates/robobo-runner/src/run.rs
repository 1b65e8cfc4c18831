//! One run: train the DQN on one task with one reward variant from one seed, evaluate it greedily, and
//! write its files.

use std::collections::BTreeMap;
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};
use std::time::Instant;

use agent::{Dqn, DqnConfig, Environment, Mode};
use reward_fsm::Machine;
use robobo_sim::GifRecorder;
use robobo_sim::Task;
use serde::{Deserialize, Serialize};

use super::plan::{RunKey, runs_of, task_label};
use super::preset::Preset;
use super::record::{EpisodeRow, RunResult, episode_header, episodes_csv};
use crate::error::{Error, Result};
use crate::files::write_atomic;
use robobo_compose::ShapedTask;
use robobo_compose::{Kind, Scenarios};
use robobo_report::TimeBreakdown;

/// The seeds of the greedy evaluation episodes: the same for every run of every grid, so that every cell is
/// judged on the same worlds.
pub const EVAL_SEED_BASE: u64 = 1_000_000_000;

/// The seed of training episode `episode` of a run seeded `run_seed`: readable in the CSV, distinct for
/// every run seed and episode below 100,000, and the same across cells (common random numbers).
pub fn episode_seed(run_seed: u64, episode: u32) -> u64 {
    run_seed * 100_000 + u64::from(episode)
}

/// The base of the seeds of the random-policy episodes whose observations make a run's probe set
/// ([`probe_set`]): apart from the training seeds ([`episode_seed`]) and the evaluation's.
pub const PROBE_SEED_BASE: u64 = 2_000_000_000;

/// Observations in a run's probe set.
pub const PROBE_SIZE: usize = 256;

/// A probe observation is taken every this many steps of the probe episodes (from the reset state on).
pub const PROBE_STRIDE: u64 = 8;

/// The most probe episodes played (for a task whose episodes end early).
const PROBE_MAX_EPISODES: u64 = 200;

/// A run's probe set for the Q-scale ([`agent::Dqn::q_scale`], the `max_q` column of `episodes.csv`):
/// [`PROBE_SIZE`] observations, one every [`PROBE_STRIDE`] steps of episodes played by a uniformly
/// random policy (`agent::UniformRandom`, seeded `PROBE_SEED_BASE + run seed`) on worlds seeded
/// `PROBE_SEED_BASE + 1000 x run seed + i`, on a composed task of its own. So the set is fixed before
/// training, the same for every reward variant of a seed (the observation depends on the reward only
/// through the phase one-hot, when observed), and taking it touches neither the agent's random streams
/// nor the training task: no trajectory changes. Random-policy states are the states of the pure
/// exploration episodes, the first of every replay buffer.
pub fn probe_set(setup: &RunSetup) -> Result<Vec<f32>> {
    let mut env = setup.shaped_task()?;
    let mut random = agent::UniformRandom::new(env.num_actions(), PROBE_SEED_BASE + setup.key.seed);
    let mut probe = Vec::with_capacity(PROBE_SIZE * env.observation_len());
    let mut taken = 0;
    for i in 0..PROBE_MAX_EPISODES {
        let mut step = 0u64;
        let seed = PROBE_SEED_BASE + 1000 * setup.key.seed + i;
        agent::play_episode(&mut env, seed, &mut random, |env| {
            if step.is_multiple_of(PROBE_STRIDE) {
                probe.extend_from_slice(env.observation());
                taken += 1;
            }
            step += 1;
            if taken == PROBE_SIZE {
                ControlFlow::Break(())
            } else {
                ControlFlow::Continue(())
            }
        })
        .map_err(agent_error(&setup.key.id()))?;
        if taken == PROBE_SIZE {
            break;
        }
    }
    Ok(probe)
}

/// A file's text and what it compiled to.
#[derive(Debug, Clone)]
struct Loaded<T> {
    path: PathBuf,
    text: String,
    value: T,
}

fn load<T>(path: &Path, compile: impl FnOnce(&str, &str) -> Result<T>) -> Result<Loaded<T>> {
    let text = crate::error::read_text(path)?;
    let value = compile(&text, &path.display().to_string())?;
    Ok(Loaded {
        path: path.to_path_buf(),
        text,
        value,
    })
}

/// A grid whose every file has loaded and whose every machine binds to every task: nothing about the
/// inputs can fail once training starts.
#[derive(Debug, Clone)]
pub struct Validated {
    /// The preset.
    pub preset: Preset,
    tasks: BTreeMap<String, Loaded<Task>>,
    machines: BTreeMap<String, Loaded<Machine>>,
    agent: Loaded<DqnConfig>,
}

/// Loads every file the preset names and binds every machine to every task.
pub fn validate(preset: Preset, scenarios: &Scenarios) -> Result<Validated> {
    let mut tasks = BTreeMap::new();
    for name in &preset.file.tasks {
        let path = scenarios.resolve(Kind::Task, name)?;
        let task = load(&path, |text, origin| {
            Task::from_ron_str(text, origin).map_err(|source| Error::Sim {
                context: format!("task {name:?}"),
                cause: source,
            })
        })?;
        tasks.insert(name.clone(), task);
    }
    let mut machines = BTreeMap::new();
    for variant in &preset.file.rewards {
        if machines.contains_key(&variant.machine) {
            continue;
        }
        let path = scenarios.resolve(Kind::Reward, &variant.machine)?;
        let machine = load(&path, |text, origin| {
            Machine::from_source(text, origin).map_err(|source| Error::Machine {
                context: format!("reward {:?}", variant.machine),
                cause: source,
            })
        })?;
        machines.insert(variant.machine.clone(), machine);
    }
    let agent_path = scenarios.resolve(Kind::Agent, &preset.file.agent)?;
    let agent = load(&agent_path, |text, origin| {
        DqnConfig::from_ron_str(text, origin).map_err(|source| Error::Agent {
            context: format!("agent {:?}", preset.file.agent),
            cause: source,
        })
    })?;
    let grid = Validated {
        preset,
        tasks,
        machines,
        agent,
    };
    // Binding checks every signal a machine reads against the task's signal table, and the agent's
    // network against the observation, before any training.
    for key in runs_of(&grid.preset)
        .into_iter()
        .filter(|k| k.seed == grid.preset.file.first_seed)
    {
        let setup = grid.setup(key);
        // Composing fails with `Invalid` only for counterfactual experience without the phase observed:
        // a preset's mistake, named as such.
        let env = setup.shaped_task().map_err(|e| match e {
            Error::Invalid(message) => Error::Invalid(format!(
                "preset {}: reward {}: {message}",
                grid.preset.path.display(),
                setup.key.reward.label()
            )),
            other => at_missing_signal(other, &grid.machines[&setup.key.reward.machine]),
        })?;
        crate::check_agent(&env, &setup.agent).map_err(|source| Error::Agent {
            context: format!("agent {:?}", grid.preset.file.agent),
            cause: source.at_value_in(&grid.agent.path.display().to_string(), &grid.agent.text),
        })?;
    }
    Ok(grid)
}

/// A binding error for a signal the task does not provide, as a file error at the signal's declaration
/// in the machine file (reward-fsm places it there), naming the binding; other errors unchanged.
fn at_missing_signal(error: Error, machine: &Loaded<Machine>) -> Error {
    let (context, cause) = match error {
        Error::Machine { context, cause }
        | Error::Compose(robobo_compose::Error::Machine { context, cause }) => (context, cause),
        other => return other,
    };
    match (cause.kind(), cause.context(), cause.line(), cause.column()) {
        (reward_fsm::ErrorKind::MissingSignal, Some(signal), Some(line), Some(column)) => Error::File {
            path: machine.path.clone(),
            line,
            column,
            message: format!("{signal} ({context}): {}", cause.message()),
        },
        _ => Error::Machine { context, cause },
    }
}

impl Validated {
    /// Every input file's kind (`task`, `reward`, `agent`), name as the preset gives it, and text, in a
    /// fixed order: what a slice's manifest hashes.
    pub fn input_texts(&self) -> Vec<(&'static str, &str, &str)> {
        let tasks = self
            .tasks
            .iter()
            .map(|(n, l)| ("task", n.as_str(), l.text.as_str()));
        let machines = (self.machines.iter()).map(|(n, l)| ("reward", n.as_str(), l.text.as_str()));
        let agent = ("agent", self.preset.file.agent.as_str(), self.agent.text.as_str());
        tasks.chain(machines).chain(std::iter::once(agent)).collect()
    }

    /// Everything run `key` needs.
    ///
    /// # Panics
    /// Never for a key of [`runs_of`] this grid's preset: every task and machine was loaded by [`validate`].
    pub fn setup(&self, key: RunKey) -> RunSetup {
        let task = &self.tasks[&key.task];
        let machine = &self.machines[&key.reward.machine];
        let mut agent = self.agent.value.clone();
        agent.counterfactual |= key.reward.counterfactual;
        RunSetup {
            episodes: self.preset.file.episodes[&key.task],
            eval_episodes: self.preset.file.eval_episodes,
            task: run_task(
                task.value.clone(),
                self.preset.file.deployable,
                self.preset.file.randomize.as_ref(),
            ),
            machine: machine.value.clone(),
            agent: agent.clone(),
            config: RunConfig {
                id: key.id(),
                task: task_label(&key.task),
                reward: key.reward.label(),
                seed: key.seed,
                phase_observation: key.reward.phase_observation,
                deployable: self.preset.file.deployable,
                randomize: self.preset.file.randomize.clone(),
                episodes: self.preset.file.episodes[&key.task],
                eval_episodes: self.preset.file.eval_episodes,
                task_file: task.path.display().to_string(),
                task_text: task.text.clone(),
                machine_file: machine.path.display().to_string(),
                machine_text: machine.text.clone(),
                agent_file: self.agent.path.display().to_string(),
                agent,
            },
            key,
        }
    }
}

/// `task` as a run trains on it: with the course interface's IR sensors when the run is `deployable`, and
/// the preset's domain randomization when it has one.
fn run_task(mut task: Task, deployable: bool, randomize: Option<&robobo_sim::Randomization>) -> Task {
    if deployable {
        task.ir = robobo_sim::interface::COURSE_IR;
    }
    if let Some(randomize) = randomize {
        task.randomize = Some(randomize.clone());
    }
    task
}

/// A run's exact configuration, written as its `config.ron`: with the full text of its task and machine
/// files, so that a run directory says everything about how its numbers came about.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunConfig {
    /// The run's id.
    pub id: String,
    /// The task's label.
    pub task: String,
    /// The reward variant's label.
    pub reward: String,
    /// The run's seed.
    pub seed: u64,
    /// Whether the machine's phase is appended to the observation.
    pub phase_observation: bool,
    /// Whether the run trained on the deployable observation (the preset's `deployable`): the task's IR
    /// is then the course interface's. A `config.ron` without the field reads it as `false`.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub deployable: bool,
    /// The preset's domain randomization, replacing the task's own (`None`: the task's). A `config.ron`
    /// without the field reads it as `None`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub randomize: Option<robobo_sim::Randomization>,
    /// Training episodes.
    pub episodes: u32,
    /// Greedy evaluation episodes.
    pub eval_episodes: u32,
    /// Where the task file was read from.
    pub task_file: String,
    /// The task file's text.
    pub task_text: String,
    /// Where the machine file was read from.
    pub machine_file: String,
    /// The machine file's text.
    pub machine_text: String,
    /// Where the agent settings were read from.
    pub agent_file: String,
    /// The agent settings.
    pub agent: DqnConfig,
}

impl RunConfig {
    /// The task the run trained on: its `task_text`, with the course interface's IR when `deployable`.
    /// `path` (the `config.ron` read) names it in errors.
    pub fn task(&self, path: &Path) -> Result<Task> {
        let task = Task::from_ron_str(&self.task_text, &self.task_file).map_err(|source| Error::Sim {
            context: path.display().to_string(),
            cause: source,
        })?;
        Ok(run_task(task, self.deployable, self.randomize.as_ref()))
    }

    /// The text of `config.ron`. An error rather than an empty text if serialising ever failed: an
    /// empty config would equal an emptied `config.ron` in [`RunSetup::check_same_config`].
    fn to_ron(&self) -> Result<String> {
        ron::ser::to_string_pretty(self, ron::ser::PrettyConfig::default())
            .map_err(|e| Error::Invalid(format!("run {}: cannot write its config as RON: {e}", self.id)))
    }
}

/// Everything one run needs.
#[derive(Debug, Clone)]
pub struct RunSetup {
    /// Which run.
    pub key: RunKey,
    /// The task.
    pub task: Task,
    /// The reward machine.
    pub machine: Machine,
    /// The agent settings.
    pub agent: DqnConfig,
    /// Training episodes.
    pub episodes: u32,
    /// Greedy evaluation episodes.
    pub eval_episodes: u32,
    /// What is written as `config.ron`.
    pub config: RunConfig,
}

impl RunSetup {
    /// The run's composed task: the task with its machine bound at the agent's discount, the phase in the
    /// observation when the reward variant asks for it, and counterfactual experience when the agent
    /// learns from it.
    pub fn shaped_task(&self) -> Result<ShapedTask> {
        let env = ShapedTask::new(
            &self.task,
            &self.machine,
            self.agent.gamma,
            self.key.reward.phase_observation,
        )?;
        if self.agent.counterfactual {
            Ok(env.with_counterfactuals()?)
        } else {
            Ok(env)
        }
    }

    /// Errors if `dir` holds a run of another configuration (its `config.ron` differs from this one's).
    pub fn check_same_config(&self, dir: &Path) -> Result<()> {
        let path = dir.join("config.ron");
        let found = std::fs::read_to_string(&path).map_err(|e| Error::io(&path, e))?;
        if found != self.config.to_ron()? {
            return Err(Error::Invalid(format!(
                "{} was written by a different configuration (a task, machine, agent or preset file changed): \
                 run the grid with --overwrite, or into another --out",
                path.display()
            )));
        }
        Ok(())
    }

    /// The seeds of the greedy evaluation episodes.
    pub fn eval_seeds(&self) -> Vec<u64> {
        (0..u64::from(self.eval_episodes))
            .map(|i| EVAL_SEED_BASE + i)
            .collect()
    }
}

pub(crate) fn agent_error(context: &str) -> impl Fn(agent::Error) -> Error + '_ {
    move |source| Error::Agent {
        context: context.to_string(),
        cause: source,
    }
}

/// Trains, evaluates and writes run `setup` into `dir` (replacing anything an interrupted attempt left
/// there); `result.json` is written last. With `gif`, also records the final greedy policy's first
/// evaluation episode there.
pub fn execute(setup: &RunSetup, dir: &Path, gif: Option<&Path>, started: Instant) -> Result<RunResult> {
    let id = setup.key.id();
    if dir.exists() {
        std::fs::remove_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    }
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    write_atomic(&dir.join("config.ron"), setup.config.to_ron()?.as_bytes())?;

    let mut env = setup.shaped_task()?;
    let mut dqn = crate::new_agent(&env, &setup.agent, setup.key.seed, &id)?;
    let probe = probe_set(setup)?;

    let term_names: Vec<String> = setup.machine.term_names().to_vec();
    let phase_names: Vec<String> = setup.machine.phase_names().map(str::to_string).collect();
    let mut rows = Vec::with_capacity(setup.episodes as usize);
    let mut total_steps = 0u64;
    for episode in 0..setup.episodes {
        let report = dqn
            .run_episode(&mut env, episode_seed(setup.key.seed, episode))
            .map_err(agent_error(&id))?;
        total_steps += report.steps;
        let q_scale = dqn.q_scale(&probe).map_err(agent_error(&id))?;
        rows.push(EpisodeRow::new(
            episode,
            &report,
            Some(q_scale),
            &env.episode_summary(),
        ));
    }
    let (learned, stepped) = (dqn.training_times(), env.step_times());
    let writing = Instant::now();
    let csv = episodes_csv(&episode_header(&term_names, &phase_names), &rows)
        .map_err(|e| Error::Invalid(format!("{id}: cannot write episodes.csv: {e}")))?;
    write_atomic(&dir.join("episodes.csv"), &csv)?;
    dqn.save(dir.join("checkpoint")).map_err(agent_error(&id))?;
    let mut output = writing.elapsed();

    let evaluating = Instant::now();
    let mut recorder = gif.map(|_| super::gif::recorder());
    let evaluation = evaluate(&mut dqn, &mut env, &setup.eval_seeds(), &id, recorder.as_mut())?;
    let evaluated = Instant::now();
    if let (Some(gif), Some(recorder)) = (gif, &recorder) {
        super::gif::save(recorder, gif)?;
    }
    output += evaluated.elapsed();
    let wall = started.elapsed();
    let measured = [
        stepped.simulate,
        stepped.machine,
        learned.act,
        learned.replay,
        learned.update,
        evaluated - evaluating,
        output,
    ];
    let time = TimeBreakdown {
        simulate_s: stepped.simulate.as_secs_f64(),
        reward_machine_s: stepped.machine.as_secs_f64(),
        act_s: learned.act.as_secs_f64(),
        replay_s: learned.replay.as_secs_f64(),
        update_s: learned.update.as_secs_f64(),
        evaluation_s: (evaluated - evaluating).as_secs_f64(),
        output_s: output.as_secs_f64(),
        other_s: wall.saturating_sub(measured.iter().sum()).as_secs_f64(),
        train_steps: total_steps,
    };
    let (metric, unit) = setup.task.kind.primary_metric();
    let result = RunResult {
        id: id.clone(),
        task: setup.config.task.clone(),
        reward: setup.config.reward.clone(),
        seed: setup.key.seed,
        metric: metric.to_string(),
        metric_unit: unit.to_string(),
        training_metric: rows.iter().map(|r| r.task_metric).collect(),
        final_metric: mean(&evaluation.metric),
        eval_collisions: evaluation.mean_collisions(),
        eval_metric: evaluation.metric,
        eval_collisions_per_episode: evaluation.collisions,
        eval_steps_to_deliver: evaluation.steps_to_deliver,
        episodes: setup.episodes,
        total_steps,
        wall_s: wall.as_secs_f64(),
        can_deliver: setup.task.target.is_some(),
        time: Some(time),
        max_q: rows
            .iter()
            .map(|r| r.max_q.is_finite().then_some(r.max_q))
            .collect(),
        secondary_metric: (setup.task.kind.secondary_metric()).map(|(n, u)| (n.to_string(), u.to_string())),
        eval_secondary: evaluation.secondary,
    };
    let json = serde_json::to_vec_pretty(&result).map_err(|e| Error::Invalid(format!("{id}: {e}")))?;
    write_atomic(&dir.join("result.json"), &json)?;
    Ok(result)
}

/// The task metrics of each greedy evaluation episode.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Evaluation {
    /// The primary metric of each episode.
    pub metric: Vec<f64>,
    /// The collisions of each episode.
    pub collisions: Vec<u32>,
    /// The delivery step of each episode, if it delivered.
    pub steps_to_deliver: Vec<Option<u32>>,
    /// The task kind's secondary metric of each episode, for a kind that has one (else empty).
    pub secondary: Vec<f64>,
}

impl Evaluation {
    /// Mean collisions per episode.
    pub fn mean_collisions(&self) -> f64 {
        mean(&self.collisions.iter().map(|&c| f64::from(c)).collect::<Vec<_>>())
    }
}

/// Greedy episodes of `dqn` in `env`, one per seed; `id` names the run in errors. With `recorder`, the
/// first episode is also recorded frame by frame (the start and every step).
pub fn evaluate(
    dqn: &mut Dqn,
    env: &mut ShapedTask,
    seeds: &[u64],
    id: &str,
    mut recorder: Option<&mut GifRecorder>,
) -> Result<Evaluation> {
    let mut evaluation = Evaluation::default();
    for (i, &seed) in seeds.iter().enumerate() {
        let mut record = if i == 0 { recorder.take() } else { None };
        dqn.play(env, seed, Mode::Greedy, |env| {
            if let Some(recorder) = record.as_deref_mut() {
                recorder.record(env.sim());
            }
            ControlFlow::Continue(())
        })
        .map_err(agent_error(id))?;
        let m = env.metrics();
        evaluation.metric.push(m.primary);
        evaluation.collisions.push(m.collisions);
        evaluation.steps_to_deliver.push(m.steps_to_deliver);
        evaluation.secondary.extend(m.secondary);
    }
    Ok(evaluation)
}

/// The report's mean, NaN for no values (a run always has evaluation episodes; the preset refuses 0).
fn mean(values: &[f64]) -> f64 {
    robobo_report::mean(values).unwrap_or(f64::NAN)
}

/// A finished run's checkpoint, with the task and machine it was trained on, rebuilt from its
/// `config.ron`: what `robobo-lab eval` and `render` need.
pub struct TrainedRun {
    /// The run's configuration.
    pub config: RunConfig,
    /// The trained agent.
    pub dqn: Dqn,
    /// The task with its reward machine, as the run trained on it.
    pub env: ShapedTask,
    /// The task.
    pub task: Task,
}

/// Loads the run in `dir` (a directory with `config.ron` and `checkpoint/`).
pub fn load_trained(dir: &Path) -> Result<TrainedRun> {
    let path = dir.join("config.ron");
    let text = std::fs::read_to_string(&path).map_err(|e| Error::io(&path, e))?;
    let config: RunConfig = ron::Options::default().from_str(&text).map_err(|e| Error::File {
        path: path.clone(),
        line: e.span.start.line,
        column: e.span.start.col,
        message: e.code.to_string(),
    })?;
    let task = config.task(&path)?;
    let machine = Machine::from_source(&config.machine_text, &config.machine_file).map_err(|source| {
        Error::Machine {
            context: path.display().to_string(),
            cause: source,
        }
    })?;
    let env = ShapedTask::new(&task, &machine, config.agent.gamma, config.phase_observation)?;
    let checkpoint = dir.join("checkpoint");
    let dqn = Dqn::load(&checkpoint, config.seed).map_err(agent_error(&config.id))?;
    if dqn.observation_len() != env.observation_len() || dqn.num_actions() != env.num_actions() {
        return Err(Error::Invalid(format!(
            "{}: the checkpoint expects {} observations and {} actions, the task gives {} and {}",
            checkpoint.display(),
            dqn.observation_len(),
            dqn.num_actions(),
            env.observation_len(),
            env.num_actions()
        )));
    }
    Ok(TrainedRun {
        config,
        dqn,
        env,
        task,
    })
}
