//! The environment contract: Gymnasium's `reset(seed)` / `step(action)`, with `terminated` (the task's
//! own end) and `truncated` (a time limit) kept apart so that a truncated episode bootstraps.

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
