//! `robobo-lab bench train`: environment steps per second of a real training run, next to the sum of
//! its parts measured alone in the same process, on one core.
//!
//! The run is the quick preset's collect cell with RF2 (`observation`), seed 0, its agent file, played
//! by the grid's own code (the preset's [`RunSetup`], [`RunSetup::shaped_task`], [`agent::Dqn::play`]) for
//! [`EPISODES`] training episodes, several times from the same seed (the same trajectory each time).
//! Its figures:
//! - `train run step`: wall time per environment step of the training loop, and `steps_per_s`;
//! - `train in_run <part>`: the run's own breakdown per step (what `result.json`'s `time` holds:
//!   simulate, reward_machine, act, replay, update), and `untimed`, the loop's remainder (each run's
//!   step minus its parts, the median over runs);
//! - `train alone <part>`: each part measured on its own, with nothing else between its calls: the
//!   composed task stepped by random actions (simulate and reward machine), greedy actions of a fresh
//!   agent of the same shape (an upper bound: early in a run most actions are random and cost nothing),
//!   replay pushes (and a batch sampled per update), and gradient steps on random batches, counted per
//!   environment step with the run's own number of updates per step;
//! - `train sum_of_parts` and `train step_vs_sum_of_parts`: their sum, and the run's step over it
//!   (1.0: a step costs exactly its parts; above: the parts slow each other down when interleaved, by
//!   evicting each other's data from the caches, or the loop costs something of its own);
//! - `train crm ...`: the cost of counterfactual experience, the reward-machine study's push_home cell
//!   RF3 with its phase observed without and with CRM, per environment step, and their ratio.

use std::ops::ControlFlow;
use std::path::Path;
use std::time::{Duration, Instant};

use agent::{Batch, Mode, ReplayBuffer, UniformRandom, play_episode};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::{Figure, median_of};
use crate::Result;
use robobo_compose::{Kind, Scenarios};
use robobo_runner::{self as grid, Preset, RunSetup, episode_seed};

/// Training episodes per timed run (collect episodes are 300 steps: 6,000 steps, 2,500 updates).
pub const EPISODES: u32 = 20;

/// The in-run parts, in the order of `result.json`'s breakdown.
const PARTS: [&str; 5] = ["simulate", "reward_machine", "act", "replay", "update"];

/// One timed training run: wall time per step and the breakdown's parts per step (microseconds), and
/// the updates made per step.
struct TimedRun {
    step_us: f64,
    parts_us: [f64; 5],
    updates_per_step: f64,
    steps: u64,
}

/// Measures the train figures, each the median of `runs` runs, with the scenario files under
/// `scenarios` (or the built-in ones).
pub fn run(runs: usize, scenarios: &Path) -> Result<Vec<Figure>> {
    let setup = quick_collect_setup(&Scenarios::new(scenarios))?;
    let mut timed = Vec::with_capacity(runs);
    let mut failure = None;
    let mut time_run = || match train(&setup) {
        Ok(run) => timed.push(run),
        Err(e) => failure = Some(e),
    };
    for _ in 0..runs.max(1) {
        time_run();
    }
    if let Some(e) = failure {
        return Err(e);
    }
    let median = |f: &dyn Fn(&TimedRun) -> f64| super::median(&timed.iter().map(f).collect::<Vec<_>>());
    let step_us = median(&|r| r.step_us);
    let in_run: Vec<f64> = (0..PARTS.len()).map(|i| median(&|r| r.parts_us[i])).collect();
    let updates_per_step = timed[0].updates_per_step;
    let steps = timed[0].steps;

    let (simulate, machine) = env_alone(&setup, runs, steps)?;
    let act = act_alone(&setup, runs)?;
    let (push, sample) = replay_alone(&setup, runs)?;
    let update = update_alone(&setup, runs)?;
    let alone = [
        simulate,
        machine,
        act,
        push + sample * updates_per_step,
        update * updates_per_step,
    ];
    let sum: f64 = alone.iter().sum();

    let mut figures = vec![
        Figure::new("train run steps_per_s", 1e6 / step_us, "steps/s"),
        Figure::new("train run step", step_us, "us/step"),
        Figure::new("train run updates_per_step", updates_per_step, "updates/step"),
    ];
    for (part, us) in PARTS.iter().zip(&in_run) {
        figures.push(Figure::new(format!("train in_run {part}"), *us, "us/step"));
    }
    // Per run, then the median: a difference of medians could even be negative.
    let untimed = median(&|r| r.step_us - r.parts_us.iter().sum::<f64>());
    figures.push(Figure::new("train in_run untimed", untimed, "us/step"));
    for (part, us) in PARTS.iter().zip(&alone) {
        figures.push(Figure::new(format!("train alone {part}"), *us, "us/step"));
    }
    figures.push(Figure::new("train alone update_each", update, "us/update"));
    figures.push(Figure::new("train sum_of_parts", sum, "us/step"));
    figures.push(Figure::new("train step_vs_sum_of_parts", step_us / sum, "ratio"));
    figures.extend(counterfactual_cost(&Scenarios::new(scenarios), runs)?);
    Ok(figures)
}

/// The quick preset's collect cell with RF2 (`observation`, no phase observation), first seed.
fn quick_collect_setup(scenarios: &Scenarios) -> Result<RunSetup> {
    cell_setup(scenarios, "quick", "collect", "observation")
}

/// The first-seed run of `task` under the reward variant labelled `label` in `preset`.
fn cell_setup(scenarios: &Scenarios, preset: &str, task: &str, label: &str) -> Result<RunSetup> {
    let preset = Preset::load(&scenarios.resolve(Kind::Grid, preset)?)?;
    let grid = grid::validate(preset, scenarios)?;
    let key = grid::runs_of(&grid.preset)
        .into_iter()
        .find(|k| k.task == task && k.reward.label() == label && k.seed == grid.preset.file.first_seed)
        .ok_or_else(|| {
            crate::Error::Invalid(format!(
                "preset {:?} has no cell {task}/{label}",
                grid.preset.name
            ))
        })?;
    Ok(grid.setup(key))
}

/// The cost of counterfactual experience in the DQN: the reward-machine study's push_home cells RF3 with
/// its phase observed, without and with CRM (one stored transition per phase), [`EPISODES`] training
/// episodes each: microseconds per environment step of each and their ratio.
fn counterfactual_cost(scenarios: &Scenarios, runs: usize) -> Result<Vec<Figure>> {
    let study = "reward_machines/push_home";
    let plain = cell_setup(scenarios, study, "push_home", "state_machine_with_phase")?;
    let crm = cell_setup(scenarios, study, "push_home", "state_machine_with_phase_crm")?;
    let (mut plain_us, mut crm_us) = (Vec::new(), Vec::new());
    // Alternated, so that a change of load hits both alike.
    for _ in 0..runs.max(1) {
        plain_us.push(train(&plain)?.step_us);
        crm_us.push(train(&crm)?.step_us);
    }
    let (plain_us, crm_us) = (super::median(&plain_us), super::median(&crm_us));
    Ok(vec![
        Figure::new("train crm plain_step", plain_us, "us/step"),
        Figure::new("train crm crm_step", crm_us, "us/step"),
        Figure::new("train crm crm_vs_plain_step", crm_us / plain_us, "ratio"),
    ])
}

fn per_step_us(time: Duration, steps: u64) -> f64 {
    time.as_secs_f64() * 1e6 / steps.max(1) as f64
}

/// [`EPISODES`] training episodes of the cell, as the grid's runner plays them.
fn train(setup: &RunSetup) -> Result<TimedRun> {
    let mut env = setup.shaped_task()?;
    let mut dqn = robobo_runner::new_agent(&env, &setup.agent, setup.key.seed, "bench")?;
    let (mut steps, mut updates) = (0, 0);
    let started = Instant::now();
    for episode in 0..EPISODES {
        let seed = episode_seed(setup.key.seed, episode);
        let report = dqn.play(&mut env, seed, Mode::Train, |_| ControlFlow::Continue(()))?;
        steps += report.steps;
        updates += report.updates;
    }
    let wall = started.elapsed();
    let (learned, stepped) = (dqn.training_times(), env.step_times());
    let parts = [
        stepped.simulate,
        stepped.machine,
        learned.act,
        learned.replay,
        learned.update,
    ];
    Ok(TimedRun {
        step_us: per_step_us(wall, steps),
        parts_us: parts.map(|t| per_step_us(t, steps)),
        updates_per_step: updates as f64 / steps.max(1) as f64,
        steps,
    })
}

/// The composed task alone, stepped by uniformly random actions for about `steps` steps: simulate and
/// reward machine per step (medians of `runs`).
fn env_alone(setup: &RunSetup, runs: usize, steps: u64) -> Result<(f64, f64)> {
    let mut results = Vec::new();
    for run in 0..runs.max(1) {
        let mut env = setup.shaped_task()?;
        let mut random = UniformRandom::new(agent::Environment::num_actions(&env), run as u64);
        let mut taken = 0;
        let mut episode = 0;
        while taken < steps {
            let seed = episode_seed(setup.key.seed, episode);
            taken += play_episode(&mut env, seed, &mut random, |_| ControlFlow::Continue(()))?.steps;
            episode += 1;
        }
        let times = env.step_times();
        results.push((
            per_step_us(times.simulate, taken),
            per_step_us(times.machine, taken),
        ));
    }
    let simulate = super::median(&results.iter().map(|r| r.0).collect::<Vec<_>>());
    let machine = super::median(&results.iter().map(|r| r.1).collect::<Vec<_>>());
    Ok((simulate, machine))
}

fn random_observations(len: usize, count: usize, rng: &mut ChaCha8Rng) -> Vec<Vec<f32>> {
    (0..count)
        .map(|_| (0..len).map(|_| rng.random_range(0.0..1.0)).collect())
        .collect()
}

/// A fresh agent of the cell's shape: microseconds per greedy action (its most expensive choice).
fn act_alone(setup: &RunSetup, runs: usize) -> Result<f64> {
    let env = setup.shaped_task()?;
    let mut dqn = robobo_runner::new_agent(&env, &setup.agent, 1, "bench")?;
    let observations = random_observations(dqn.observation_len(), 64, &mut ChaCha8Rng::seed_from_u64(2));
    let count = 20_000;
    let mut failure = None;
    let us = median_of(runs, || {
        let mut sink = 0;
        let started = Instant::now();
        for i in 0..count {
            match dqn.act_greedy(&observations[i % observations.len()]) {
                Ok(a) => sink += a,
                Err(e) => failure = Some(e),
            }
        }
        std::hint::black_box(sink);
        started.elapsed().as_secs_f64() * 1e6 / count as f64
    });
    failure.map_or(Ok(us), |e| Err(e.into()))
}

/// The replay buffer of the cell's size alone: microseconds per push and per sampled batch.
fn replay_alone(setup: &RunSetup, runs: usize) -> Result<(f64, f64)> {
    let env = setup.shaped_task()?;
    let len = agent::Environment::observation_len(&env);
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let observations = random_observations(len, 64, &mut rng);
    let mut buffer = ReplayBuffer::new(len, setup.agent.buffer_size);
    let count = 20_000;
    let mut failure = None;
    let push = median_of(runs, || {
        let started = Instant::now();
        for i in 0..count {
            let (o, next) = (&observations[i % 64], &observations[(i + 1) % 64]);
            if let Err(e) = buffer.push(o, i % 5, 0.5, next, i % 300 == 299) {
                failure = Some(e);
            }
        }
        started.elapsed().as_secs_f64() * 1e6 / count as f64
    });
    if let Some(e) = failure {
        return Err(e.into());
    }
    let mut batch = Batch::default();
    let samples = 5_000;
    let sample = median_of(runs, || {
        let started = Instant::now();
        for _ in 0..samples {
            buffer.sample(setup.agent.batch_size, &mut rng, &mut batch);
        }
        std::hint::black_box(&batch);
        started.elapsed().as_secs_f64() * 1e6 / samples as f64
    });
    Ok((push, sample))
}

/// Gradient steps of a fresh agent of the cell's shape on random batches: microseconds per update.
fn update_alone(setup: &RunSetup, runs: usize) -> Result<f64> {
    let env = setup.shaped_task()?;
    let mut dqn = robobo_runner::new_agent(&env, &setup.agent, 4, "bench")?;
    let (len, actions, size) = (dqn.observation_len(), dqn.num_actions(), setup.agent.batch_size);
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let batches: Vec<Batch> = (0..8)
        .map(|_| Batch {
            observations: (0..size * len).map(|_| rng.random_range(0.0..1.0)).collect(),
            next_observations: (0..size * len).map(|_| rng.random_range(0.0..1.0)).collect(),
            actions: (0..size).map(|_| rng.random_range(0..actions as u32)).collect(),
            rewards: (0..size).map(|_| rng.random_range(-1.0..1.0)).collect(),
            terminated: (0..size).map(|_| rng.random_bool(0.01)).collect(),
        })
        .collect();
    let count = 1_000;
    let mut failure = None;
    let us = median_of(runs, || {
        let started = Instant::now();
        for i in 0..count {
            if let Err(e) = dqn.train_on_batch(&batches[i % batches.len()]) {
                failure = Some(e);
            }
        }
        started.elapsed().as_secs_f64() * 1e6 / count as f64
    });
    failure.map_or(Ok(us), |e| Err(e.into()))
}
