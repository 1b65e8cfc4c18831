//! Many environments stepped together, for batched action selection.

use crate::env::{Env, StepResult};
use crate::error::{ErrorKind, SimError};
use crate::task::Task;

/// A vector of environments of one task, stepped in lock-step on the calling thread.
///
/// It does not reset finished environments by itself: after a step whose result is `done()`, call
/// [`VecEnv::reset_one`] for that index before stepping it again (or [`VecEnv::reset`] for all).
pub struct VecEnv {
    envs: Vec<Env>,
    observations: Vec<f32>,
    results: Vec<StepResult>,
}

impl VecEnv {
    /// `count` environments of `task`.
    pub fn new(task: &Task, count: usize) -> Result<VecEnv, SimError> {
        let envs = (0..count)
            .map(|_| Env::new(task))
            .collect::<Result<Vec<_>, _>>()?;
        let len = task.observation_len();
        let mut v = VecEnv {
            envs,
            observations: vec![0.0; len * count],
            results: Vec::with_capacity(count),
        };
        v.gather();
        Ok(v)
    }

    /// The number of environments.
    pub fn len(&self) -> usize {
        self.envs.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.envs.is_empty()
    }

    /// Resets every environment, environment `i` with `seeds[i]`.
    pub fn reset(&mut self, seeds: &[u64]) -> Result<&[f32], SimError> {
        self.check_len(seeds.len())?;
        for (env, &seed) in self.envs.iter_mut().zip(seeds) {
            env.reset(seed);
        }
        self.gather();
        Ok(&self.observations)
    }

    /// Resets environment `i` with `seed` and returns its first observation.
    pub fn reset_one(&mut self, i: usize, seed: u64) -> Result<&[f32], SimError> {
        let count = self.envs.len();
        let env = self
            .envs
            .get_mut(i)
            .ok_or_else(|| SimError::new(ErrorKind::NoSuchEnv { index: i, count }))?;
        env.reset(seed);
        self.gather();
        Ok(self.envs[i].observation())
    }

    /// Steps environment `i` with `actions[i]`.
    pub fn step(&mut self, actions: &[usize]) -> Result<&[StepResult], SimError> {
        self.check_len(actions.len())?;
        self.results.clear();
        for (env, &action) in self.envs.iter_mut().zip(actions) {
            self.results.push(env.step(action)?);
        }
        self.gather();
        Ok(&self.results)
    }

    /// All observations, environment after environment (`len() * observation_len` values).
    pub fn observations(&self) -> &[f32] {
        &self.observations
    }

    /// The environments.
    pub fn envs(&self) -> &[Env] {
        &self.envs
    }

    fn check_len(&self, given: usize) -> Result<(), SimError> {
        if given == self.envs.len() {
            Ok(())
        } else {
            Err(SimError::new(ErrorKind::BatchSize {
                given,
                expected: self.envs.len(),
            }))
        }
    }

    fn gather(&mut self) {
        let mut at = 0;
        for env in &self.envs {
            let o = env.observation();
            self.observations[at..at + o.len()].copy_from_slice(o);
            at += o.len();
        }
    }
}
