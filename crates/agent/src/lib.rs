//! A Deep Q-Network on candle for any discrete-action environment.
//!
//! The learner of the source paper (seed 002): an MLP `observation -> 128 -> 128 -> actions` with ReLU,
//! Smooth L1 (Huber) loss on the TD error, Adam, a uniform replay buffer, a target network, and
//! epsilon-greedy exploration that starts with episodes of pure exploration.
//!
//! - [`Environment`]: the contract an environment implements (`reset(seed)`, `step(action)` returning
//!   [`EnvStep`] with `terminated` and `truncated` kept apart: a truncated episode bootstraps).
//! - [`DqnConfig`]: every setting, read from RON (`scenarios/agents/*.ron`), with documented defaults.
//! - [`play_episode`]: the one episode loop (reset, act, step, learn) for any [`Controller`], with a
//!   `watch` hook after the reset and every step (to record a frame, or stop early).
//! - [`Dqn`]: the agent. [`Dqn::play`] plays one episode through that loop, training ([`Mode::Train`]) or
//!   greedy ([`Mode::Greedy`]), and returns an [`EpisodeReport`]; [`Dqn::run_episode`] and
//!   [`Dqn::evaluate`] are its two common uses; [`Dqn::act_greedy`],
//!   [`Dqn::act_greedy_batch`] choose actions; [`Dqn::save`] / [`Dqn::load`] write and read checkpoints
//!   (safetensors + RON).
//! - [`CandleReference`]: the same update written the straightforward candle way, the yardstick the
//!   fused training step is tested and benchmarked against.
//! - Pixels (seed 001's camera agent): with [`DqnConfig::conv_layers`] ([`ConvLayer`]) and
//!   [`Dqn::for_images`], the same agent puts convolutions + ReLU in front of its dense layers, for
//!   observations that are stacked frames `(channels, height, width)`. They run as im2col + the same
//!   single-threaded matrix kernel, with a hand-written backward pass checked against candle's
//!   `Conv2d` autograd.
//! - Seed 000's tabular learner: [`FiniteMdp`], [`explore`] (uniform random actions within a [`Budget`]),
//!   [`TabularModel`] (counts for P, means for r), [`policy_iteration`] (exact evaluation by
//!   [`solve_markov_reward`]).
//! - Tabular Q-learning for finite environments: [`QLearner`] with [`QLearningConfig`] (the reference
//!   implementation of reward machines' settings by default), and counterfactual experience (CRM) through
//!   [`CounterfactualMdp`]: each step updates once per [`Experience`] the environment hands over.
//!
//! A run is deterministic from its seed and uses one thread: the training step calls candle's matrix
//! kernel (`gemm`) directly with no thread pool, so the numbers do not depend on `RAYON_NUM_THREADS`.
//! On a CPU with AVX-512F, or AVX2 and FMA, a plain MLP's dense layers run instead on a kernel written
//! for these shapes (`fused_mlp.rs`, [`Kernel::FusedAvx512`], [`Kernel::FusedAvx2`]), chosen at run
//! time. The two fused variants give the same numbers bit for bit; they round differently from the
//! generic one (within 1e-5 on the tests' networks), so a run's numbers depend on whether the CPU
//! selects a fused kernel ([`Dqn::kernel`] says which; [`Dqn::set_kernel`] chooses).
//!
//! # Example
//!
//! ```
//! use agent::{Dqn, DqnConfig, EnvStep, Environment};
//!
//! /// Two states; action 1 in state 0 reaches the goal (reward 1, terminated).
//! struct Coin { state: usize, obs: [f32; 2], steps: u32 }
//! impl Environment for Coin {
//!     type Error = std::convert::Infallible;
//!     fn observation_len(&self) -> usize { 2 }
//!     fn num_actions(&self) -> usize { 2 }
//!     fn reset(&mut self, _seed: u64) -> Result<(), Self::Error> {
//!         self.state = 0; self.obs = [1.0, 0.0]; self.steps = 0; Ok(())
//!     }
//!     fn observation(&self) -> &[f32] { &self.obs }
//!     fn step(&mut self, action: usize) -> Result<EnvStep, Self::Error> {
//!         self.steps += 1;
//!         let goal = action == 1;
//!         Ok(EnvStep { reward: if goal { 1.0 } else { 0.0 }, terminated: goal, truncated: self.steps >= 10 })
//!     }
//! }
//!
//! let config = DqnConfig { learning_starts: 32, batch_size: 16, train_frequency: 1,
//!     epsilon: agent::EpsilonSchedule { exploration_episodes: 5, ..Default::default() },
//!     ..Default::default() };
//! let mut dqn = Dqn::new(2, 2, &config, 7)?;
//! let mut env = Coin { state: 0, obs: [0.0; 2], steps: 0 };
//! for episode in 0..20 {
//!     let report = dqn.run_episode(&mut env, episode)?;
//!     assert!(report.steps >= 1 && report.steps <= 10);
//! }
//! assert_eq!(dqn.episodes(), 20);
//! let greedy = dqn.evaluate(&mut env, &[100, 101])?;
//! assert_eq!(greedy.len(), 2);
//! # Ok::<(), agent::Error>(())
//! ```

#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used, clippy::panic))]
#![deny(missing_docs)]

mod aligned;
mod architecture;
mod checkpoint;
mod config;
mod conv;
mod dqn;
mod episode;
mod error;
mod fused_mlp;
mod kernels;
mod learner;
mod lstm;
mod network;
mod qlearning;
mod reference;
mod replay;
mod tabular;

#[cfg(test)]
mod conv_tests;
#[cfg(test)]
mod tests;

pub use checkpoint::{META_FILE, WEIGHTS_FILE};
pub use config::{Decay, DqnConfig, EpsilonSchedule, MAX_CONV_SIZE, TargetUpdate};
pub use conv::ConvLayer;
pub use dqn::{Dqn, EpisodeReport, Greedy, MAX_AGENT_VALUES, Mode, QScale, TrainingTimes, check_size};
pub use episode::{Controller, Played, UniformRandom, play_episode};
pub use error::{Error, ErrorKind, Location};
pub use fused_mlp::{FmaProbeShape, dense_forward_probe, fma_probe, fma_probe_shape};
pub use network::Kernel;
pub use qlearning::{CounterfactualMdp, EpisodeRecord, Experience, QLearner, QLearningConfig, Training};
pub use reference::CandleReference;
pub use replay::{Batch, ReplayBuffer, Transition};
pub use rl_env::{Counterfactuals, EnvStep, Environment, ShapeError};
pub use tabular::{
    Budget, Exploration, FiniteMdp, MdpStep, Policy, TabularError, TabularErrorKind, TabularModel,
    evaluate_policy, explore, policy_iteration, solve_markov_reward,
};
