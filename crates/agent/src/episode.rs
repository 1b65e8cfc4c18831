//! The one episode loop: reset, then act, step and (when learning) learn until the episode ends.
//!
//! Every episode anywhere in the workspace is played by [`play_episode`]: the DQN's training and greedy
//! episodes ([`crate::Dqn::play`]), a uniformly random policy ([`UniformRandom`]), the recording of a GIF
//! and the evaluation of a trained run. What differs is only who chooses the actions (a [`Controller`])
//! and what the caller looks at after each step (the `watch` hook, which can also stop the episode).

use std::ops::ControlFlow;
use std::time::{Duration, Instant};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::error::Error;
use rl_env::{Counterfactuals, EnvStep, Environment};

/// Who chooses the actions of an episode, and what it learns from the steps.
pub trait Controller {
    /// The action for `observation`.
    fn act(&mut self, observation: &[f32]) -> Result<usize, Error>;

    /// Learns from one step `(observation, action, step, next_observation)`; returns the sum and count of
    /// the losses of the gradient steps it made. Controllers that do not learn keep the default (none).
    fn learn(
        &mut self,
        _observation: &[f32],
        _action: usize,
        _step: EnvStep,
        _next_observation: &[f32],
    ) -> Result<(f64, u64), Error> {
        Ok((0.0, 0))
    }

    /// As [`Controller::learn`], with the environment's counterfactual experiences of the step (see
    /// [`Environment::counterfactuals`]); [`play_episode`] calls this. The default ignores them and
    /// calls [`Controller::learn`].
    fn learn_step(
        &mut self,
        observation: &[f32],
        action: usize,
        step: EnvStep,
        next_observation: &[f32],
        _counterfactuals: Option<&Counterfactuals>,
    ) -> Result<(f64, u64), Error> {
        self.learn(observation, action, step, next_observation)
    }
}

/// What [`play_episode`] measured of one episode.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Played {
    /// The seed the environment was reset with.
    pub seed: u64,
    /// Steps taken.
    pub steps: u64,
    /// Sum of the rewards the controller saw (`f32` rewards summed in `f64`).
    pub episode_return: f64,
    /// The episode ended by the task itself.
    pub terminated: bool,
    /// The episode was cut by a time limit. Neither flag is set when `watch` stopped the episode.
    pub truncated: bool,
    /// Sum of the losses of the gradient steps made during the episode.
    pub loss_sum: f64,
    /// Gradient steps made during the episode.
    pub updates: u64,
    /// Wall-clock time of the episode, environment included.
    pub wall_time: Duration,
}

impl Played {
    /// The mean loss of the episode's gradient steps, `None` when there were none.
    pub fn mean_loss(&self) -> Option<f64> {
        (self.updates > 0).then(|| self.loss_sum / self.updates as f64)
    }
}

/// Plays one episode of `env` from `seed` with `controller`: reset, then repeatedly act on the current
/// observation, step, and let the controller learn from the transition, until the environment ends the
/// episode (terminated or truncated) or `watch` breaks. `watch` sees the environment after the reset and
/// after every step (a GIF recorder draws a frame there; a step limit breaks). Afterwards `env` still holds
/// the episode's final state, for the caller's metrics.
pub fn play_episode<E: Environment, C: Controller + ?Sized>(
    env: &mut E,
    seed: u64,
    controller: &mut C,
    mut watch: impl FnMut(&E) -> ControlFlow<()>,
) -> Result<Played, Error> {
    let start = Instant::now();
    env.reset(seed).map_err(|e| Error::environment("reset", e))?;
    let mut played = Played {
        seed,
        steps: 0,
        episode_return: 0.0,
        terminated: false,
        truncated: false,
        loss_sum: 0.0,
        updates: 0,
        wall_time: Duration::ZERO,
    };
    // The observation the action was chosen on, kept across the step (which replaces the env's).
    let mut current = Vec::with_capacity(env.observation_len());
    let mut stop = watch(env).is_break();
    while !stop {
        current.clear();
        current.extend_from_slice(env.observation());
        let action = controller.act(&current)?;
        let step = env.step(action).map_err(|e| Error::environment("step", e))?;
        played.steps += 1;
        played.episode_return += f64::from(step.reward);
        let (loss_sum, updates) =
            controller.learn_step(&current, action, step, env.observation(), env.counterfactuals())?;
        played.loss_sum += loss_sum;
        played.updates += updates;
        (played.terminated, played.truncated) = (step.terminated, step.truncated);
        // The final state is shown too; the episode is over whatever the hook says.
        stop = watch(env).is_break() || step.terminated || step.truncated;
    }
    played.wall_time = start.elapsed();
    Ok(played)
}

/// Uniformly random actions from a ChaCha8 stream: a baseline policy, and what `robobo-lab render` plays
/// without a trained run.
#[derive(Debug, Clone)]
pub struct UniformRandom {
    rng: ChaCha8Rng,
    num_actions: usize,
}

impl UniformRandom {
    /// Random actions in `0..num_actions` from the stream `ChaCha8Rng::seed_from_u64(seed)`.
    pub fn new(num_actions: usize, seed: u64) -> Self {
        Self {
            rng: ChaCha8Rng::seed_from_u64(seed),
            num_actions,
        }
    }
}

impl Controller for UniformRandom {
    fn act(&mut self, _observation: &[f32]) -> Result<usize, Error> {
        if self.num_actions == 0 {
            return Err(Error::shape("number of actions (at least)", 1, 0));
        }
        Ok(self.rng.random_range(0..self.num_actions))
    }
}
