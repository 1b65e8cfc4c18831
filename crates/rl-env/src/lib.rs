//! The environment contract of reinforcement learning, with no learner attached: Gymnasium's
//! `reset(seed)` / `step(action)`, with `terminated` (the task's own end) and `truncated` (a time limit)
//! kept apart so that a truncated episode bootstraps.
//!
//! - [`Environment`]: what an environment implements, and what a learner (the `agent` crate's DQN and
//!   tabular learners) or a Python binding drives.
//! - [`EnvStep`]: what one step returns besides the observation.
//! - [`Counterfactuals`]: the step seen from other states it could have started in (counterfactual
//!   experience for reward machines, CRM), offered by [`Environment::counterfactuals`].
//! - [`ShapeError`]: an observation of the wrong length, the crate's one error.
//!
//! # Example
//!
//! ```
//! use rl_env::{EnvStep, Environment};
//!
//! /// A corridor of `len` cells; action 1 moves right, the last cell ends the task.
//! struct Corridor { len: usize, at: usize, obs: [f32; 1] }
//! impl Environment for Corridor {
//!     type Error = std::convert::Infallible;
//!     fn observation_len(&self) -> usize { 1 }
//!     fn num_actions(&self) -> usize { 2 }
//!     fn reset(&mut self, _seed: u64) -> Result<(), Self::Error> {
//!         self.at = 0; self.obs = [0.0]; Ok(())
//!     }
//!     fn observation(&self) -> &[f32] { &self.obs }
//!     fn step(&mut self, action: usize) -> Result<EnvStep, Self::Error> {
//!         self.at = (self.at + action).min(self.len - 1);
//!         self.obs = [self.at as f32];
//!         let done = self.at == self.len - 1;
//!         Ok(EnvStep { reward: if done { 1.0 } else { 0.0 }, terminated: done, truncated: false })
//!     }
//! }
//!
//! let mut env = Corridor { len: 3, at: 0, obs: [0.0] };
//! env.reset(0)?;
//! assert!(!env.step(1)?.terminated);
//! let last = env.step(1)?;
//! assert_eq!((last.reward, last.terminated, env.observation()), (1.0, true, &[2.0][..]));
//! # Ok::<(), std::convert::Infallible>(())
//! ```

#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used, clippy::panic))]
#![deny(missing_docs)]

/// An observation handed to [`Counterfactuals::push`] whose length is not the set's.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{what}: expected length {expected}, found {found}")]
pub struct ShapeError {
    /// Which observation: `counterfactual observation` or `counterfactual next observation`.
    pub what: &'static str,
    /// The set's observation length.
    pub expected: usize,
    /// The length handed over.
    pub found: usize,
}

/// A discrete-action environment the DQN can learn in.
pub trait Environment {
    /// The environment's own error.
    type Error: std::error::Error + Send + Sync + 'static;
    /// Length of every observation.
    fn observation_len(&self) -> usize;
    /// Number of discrete actions; actions are `0..num_actions()`.
    fn num_actions(&self) -> usize;
    /// Starts an episode; the same seed must give the same episode.
    fn reset(&mut self, seed: u64) -> Result<(), Self::Error>;
    /// The current observation (after the last `reset` or `step`).
    fn observation(&self) -> &[f32];
    /// Applies `action`; the new observation is then [`Environment::observation`].
    fn step(&mut self, action: usize) -> Result<EnvStep, Self::Error>;
    /// The last step's counterfactual experiences (the step seen from other states it could have started
    /// in, the real one included), for agents with counterfactual experience (CRM); `None` (the default)
    /// when the environment offers none.
    fn counterfactuals(&self) -> Option<&Counterfactuals> {
        None
    }
}

/// A step's counterfactual experiences, stored flat: experience `i` is `(observation(i), reward[i],
/// next_observation(i), terminated[i])`, every observation of the same length. Filled by an environment
/// on each step, read by the agent; reused from step to step, so steady-state stepping does not allocate.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Counterfactuals {
    observation_len: usize,
    observations: Vec<f32>,
    next_observations: Vec<f32>,
    rewards: Vec<f32>,
    terminated: Vec<bool>,
}

impl Counterfactuals {
    /// An empty set of experiences of observations of `observation_len` values.
    pub fn new(observation_len: usize) -> Self {
        Self {
            observation_len,
            ..Self::default()
        }
    }

    /// Removes every experience (keeps the memory).
    pub fn clear(&mut self) {
        self.observations.clear();
        self.next_observations.clear();
        self.rewards.clear();
        self.terminated.clear();
    }

    /// Adds one experience; the action is the step's own. Fails on an observation of the wrong length.
    pub fn push(
        &mut self,
        observation: &[f32],
        reward: f32,
        next_observation: &[f32],
        terminated: bool,
    ) -> Result<(), ShapeError> {
        let n = self.observation_len;
        for (what, o) in [
            ("counterfactual observation", observation),
            ("counterfactual next observation", next_observation),
        ] {
            if o.len() != n {
                return Err(ShapeError {
                    what,
                    expected: n,
                    found: o.len(),
                });
            }
        }
        self.observations.extend_from_slice(observation);
        self.next_observations.extend_from_slice(next_observation);
        self.rewards.push(reward);
        self.terminated.push(terminated);
        Ok(())
    }

    /// The number of experiences.
    pub fn len(&self) -> usize {
        self.rewards.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.rewards.is_empty()
    }

    /// The length of every observation.
    pub fn observation_len(&self) -> usize {
        self.observation_len
    }

    /// Experience `i`: `(observation, reward, next_observation, terminated)`, `None` past the end.
    pub fn get(&self, i: usize) -> Option<(&[f32], f32, &[f32], bool)> {
        let n = self.observation_len;
        Some((
            self.observations.get(i * n..(i + 1) * n)?,
            *self.rewards.get(i)?,
            self.next_observations.get(i * n..(i + 1) * n)?,
            *self.terminated.get(i)?,
        ))
    }
}

/// What one step returned besides the observation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EnvStep {
    /// The (shaped) reward for this step.
    pub reward: f32,
    /// The task itself ended (goal reached, failure): the TD target does not bootstrap.
    pub terminated: bool,
    /// The episode was cut short (time limit): the TD target still bootstraps.
    pub truncated: bool,
}
