//! The replay buffer: a ring of the last `capacity` transitions, stored column by column, sampled
//! uniformly with replacement (like CleanRL's and Stable-Baselines3's buffers).

use rand::Rng;
use rand_chacha::ChaCha8Rng;

use crate::error::Error;

/// A fixed-capacity ring of transitions `(s, a, r, s', terminated)`.
#[derive(Debug, Clone)]
pub struct ReplayBuffer {
    observation_len: usize,
    capacity: usize,
    /// Next slot to write.
    cursor: usize,
    len: usize,
    observations: Vec<f32>,
    next_observations: Vec<f32>,
    actions: Vec<u32>,
    rewards: Vec<f32>,
    terminated: Vec<bool>,
}

/// One sampled batch, column by column; buffers are reused between samples.
#[derive(Debug, Clone, Default)]
pub struct Batch {
    /// `len x observation_len`, row-major.
    pub observations: Vec<f32>,
    /// `len x observation_len`, row-major.
    pub next_observations: Vec<f32>,
    /// The actions taken.
    pub actions: Vec<u32>,
    /// The rewards received.
    pub rewards: Vec<f32>,
    /// Whether `s'` ended the task (no bootstrap).
    pub terminated: Vec<bool>,
}

impl Batch {
    /// Number of transitions.
    pub fn len(&self) -> usize {
        self.actions.len()
    }

    /// True when the batch holds no transition.
    pub fn is_empty(&self) -> bool {
        self.actions.is_empty()
    }
}

/// One stored transition, borrowed from the buffer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Transition<'a> {
    /// The observation the action was chosen in.
    pub observation: &'a [f32],
    /// The action taken.
    pub action: usize,
    /// The reward received.
    pub reward: f32,
    /// The observation after the step.
    pub next_observation: &'a [f32],
    /// Whether the step ended the task (a truncation is stored as `false`).
    pub terminated: bool,
}

impl ReplayBuffer {
    /// An empty buffer for `capacity` transitions of observations of length `observation_len`.
    pub fn new(observation_len: usize, capacity: usize) -> Self {
        Self {
            observation_len,
            capacity,
            cursor: 0,
            len: 0,
            observations: vec![0.0; capacity * observation_len],
            next_observations: vec![0.0; capacity * observation_len],
            actions: vec![0; capacity],
            rewards: vec![0.0; capacity],
            terminated: vec![false; capacity],
        }
    }

    /// Transitions held (at most the capacity).
    pub fn len(&self) -> usize {
        self.len
    }

    /// True before the first push.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The capacity.
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// Stores a transition, overwriting the oldest when full.
    pub fn push(
        &mut self,
        observation: &[f32],
        action: usize,
        reward: f32,
        next_observation: &[f32],
        terminated: bool,
    ) -> Result<(), Error> {
        let n = self.observation_len;
        if observation.len() != n {
            return Err(Error::shape("replay observation", n, observation.len()));
        }
        if next_observation.len() != n {
            return Err(Error::shape("replay next observation", n, next_observation.len()));
        }
        if self.capacity == 0 {
            return Ok(());
        }
        let i = self.cursor;
        self.observations[i * n..(i + 1) * n].copy_from_slice(observation);
        self.next_observations[i * n..(i + 1) * n].copy_from_slice(next_observation);
        self.actions[i] = action as u32;
        self.rewards[i] = reward;
        self.terminated[i] = terminated;
        self.cursor = (i + 1) % self.capacity;
        self.len = (self.len + 1).min(self.capacity);
        Ok(())
    }

    /// Fills `batch` with `size` transitions drawn uniformly with replacement. An empty buffer yields an
    /// empty batch.
    pub fn sample(&self, size: usize, rng: &mut ChaCha8Rng, batch: &mut Batch) {
        let n = self.observation_len;
        let size = if self.len == 0 { 0 } else { size };
        batch.observations.resize(size * n, 0.0);
        batch.next_observations.resize(size * n, 0.0);
        batch.actions.resize(size, 0);
        batch.rewards.resize(size, 0.0);
        batch.terminated.resize(size, false);
        for k in 0..size {
            let i = rng.random_range(0..self.len);
            batch.observations[k * n..(k + 1) * n].copy_from_slice(&self.observations[i * n..(i + 1) * n]);
            batch.next_observations[k * n..(k + 1) * n]
                .copy_from_slice(&self.next_observations[i * n..(i + 1) * n]);
            batch.actions[k] = self.actions[i];
            batch.rewards[k] = self.rewards[i];
            batch.terminated[k] = self.terminated[i];
        }
    }

    /// The transition stored in slot `slot` (`0..capacity`), or `None` for a slot not yet written.
    pub fn slot(&self, slot: usize) -> Option<Transition<'_>> {
        if slot >= self.len {
            return None;
        }
        let n = self.observation_len;
        Some(Transition {
            observation: &self.observations[slot * n..(slot + 1) * n],
            action: self.actions[slot] as usize,
            reward: self.rewards[slot],
            next_observation: &self.next_observations[slot * n..(slot + 1) * n],
            terminated: self.terminated[slot],
        })
    }
}
