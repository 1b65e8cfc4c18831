//! The agent: epsilon-greedy acting, the replay buffer and the training schedule; its episodes are played by
//! the one episode loop ([`crate::episode::play_episode`]).

use std::ops::ControlFlow;
use std::time::{Duration, Instant};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::architecture::Architecture;
use crate::config::{DqnConfig, TargetUpdate};
use crate::episode::{Controller, play_episode};
use crate::error::{Error, ErrorKind};
use crate::learner::Learner;
use crate::network::{Activations, Kernel, argmax, forward_one};
use crate::replay::{Batch, ReplayBuffer};
use rl_env::{Counterfactuals, EnvStep, Environment};

/// Random streams drawn from one seed, so that changing one use never shifts another.
const INIT_STREAM: u64 = 0;
const ACTION_STREAM: u64 = 1;
const REPLAY_STREAM: u64 = 2;

/// A ChaCha8 stream `stream` of `seed`.
pub(crate) fn stream(seed: u64, stream: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(stream);
    rng
}

/// The most `f32` values one agent may hold: its weights five times (online, target, gradients, Adam's
/// two moments), the replay buffer's observations, and the activations of its batches. 2^31 values, 8 GiB:
/// far above any network here (the pixel CNN's agent holds about 10^8), and small enough that a size
/// typed by mistake is refused instead of ending the process on a failed allocation.
pub const MAX_AGENT_VALUES: f64 = 2_147_483_648.0;

/// Refuses an agent whose memory would pass [`MAX_AGENT_VALUES`], before anything is built
/// ([`Dqn::new`] and [`Dqn::for_images`] call it; a runner calls it to refuse a file before training). Computed in
/// `f64` from the raw sizes, so that no size, however large, can overflow; it over-approximates what
/// the network, the learner and the buffer allocate. `image` is `(channels, height, width)` for an agent
/// on images, else `None` and the observation is `observation_len` flat values.
pub fn check_size(
    observation_len: usize,
    image: Option<(usize, usize, usize)>,
    num_actions: usize,
    config: &DqnConfig,
) -> Result<(), Error> {
    let f = |n: usize| n as f64;
    let batch = f(config.batch_size);
    let (mut params, mut activations) = (0.0f64, 0.0f64);
    let mut features = f(observation_len);
    if let Some((c, h, w)) = image {
        let frames = if config.lstm.is_some() { f(c) } else { 1.0 };
        let (mut c, mut h, mut w) = (if config.lstm.is_some() { 1.0 } else { f(c) }, f(h), f(w));
        for layer in &config.conv_layers {
            let (k, stride) = (f(layer.kernel), f(layer.stride).max(1.0));
            let (oh, ow) = (
                ((h - k) / stride).floor().max(0.0) + 1.0,
                ((w - k) / stride).floor().max(0.0) + 1.0,
            );
            let out = f(layer.channels);
            params += out * c * k * k + out;
            // im2col columns, the output, and their gradients, per image of the batch.
            activations += 2.0 * frames * batch * (c * k * k * oh * ow + out * oh * ow);
            (c, h, w) = (out, oh, ow);
        }
        features = c * h * w;
        if let Some(units) = config.lstm {
            let units = f(units);
            params += 4.0 * units * (features + units + 2.0);
            activations += frames * batch * (8.0 * units + features);
            features = units;
        }
        activations += batch * f(observation_len);
    }
    let mut width = features;
    for &next in config.hidden_sizes.iter().chain(std::iter::once(&num_actions)) {
        params += (width + 1.0) * f(next);
        activations += 4.0 * batch * (width + f(next));
        width = f(next);
    }
    let replay = 2.0 * f(config.buffer_size) * f(observation_len);
    let total = 5.0 * params + replay + 3.0 * activations;
    if total <= MAX_AGENT_VALUES {
        return Ok(());
    }
    let field = if replay >= 5.0 * params && replay >= 3.0 * activations {
        "buffer_size"
    } else if 5.0 * params >= 3.0 * activations {
        if config.conv_layers.is_empty() && config.lstm.is_none() {
            "hidden_sizes"
        } else {
            "conv_layers"
        }
    } else {
        "batch_size"
    };
    Err(Error::invalid(
        field,
        format!(
            "the agent would hold {total:.3e} values ({params:.3e} weights, 5 copies; {replay:.3e} in the replay \
             buffer; {activations:.3e} activations, 3 batches), more than the limit of {MAX_AGENT_VALUES:.3e} \
             (8 GiB): make the network, the buffer or the batch smaller"
        ),
    ))
}

/// [`check_size`] for a checkpoint's `agent.ron` at `path`, whose sizes are read from a file too; an
/// image's size must be representable.
pub(crate) fn check_checkpoint_size(
    path: &std::path::Path,
    observation_len: usize,
    image: Option<(usize, usize, usize)>,
    num_actions: usize,
    config: &DqnConfig,
) -> Result<(), Error> {
    let refuse = |message: String| {
        Error::from(crate::error::ErrorKind::Checkpoint {
            path: path.to_path_buf(),
            message,
        })
    };
    if observation_len == 0 || num_actions == 0 {
        return Err(refuse(format!(
            "observation_len {observation_len} and num_actions {num_actions} must be at least 1"
        )));
    }
    if let Some((c, h, w)) = image
        && c.checked_mul(h).and_then(|n| n.checked_mul(w)) != Some(observation_len)
    {
        return Err(refuse(format!(
            "observation_len {observation_len} does not match the image {:?}",
            (c, h, w)
        )));
    }
    check_size(observation_len, image, num_actions, config).map_err(|e| refuse(e.to_string()))
}

/// [`Dqn::update_flops`] for dense widths `sizes` (observation first, actions last).
pub(crate) fn update_flops(sizes: &[usize], batch: usize, double_dqn: bool) -> f64 {
    let p: f64 = sizes.windows(2).map(|w| (w[0] * w[1]) as f64).sum();
    let first = match sizes {
        [a, b, ..] => (a * b) as f64,
        _ => 0.0,
    };
    let forwards = if double_dqn { 3.0 } else { 2.0 };
    2.0 * batch as f64 * (forwards * p + 2.0 * p - first)
}

/// A Deep Q-Network agent: online and target networks, Adam, a replay buffer, epsilon-greedy
/// exploration. Everything it does follows from its seed; it uses one thread.
#[derive(Debug, Clone)]
pub struct Dqn {
    config: DqnConfig,
    pub(crate) learner: Learner,
    buffer: ReplayBuffer,
    batch: Batch,
    action_rng: ChaCha8Rng,
    replay_rng: ChaCha8Rng,
    pub(crate) total_steps: u64,
    pub(crate) episodes: u64,
    pub(crate) decay_steps: u64,
    updates: u64,
    scratch: [Vec<f32>; 2],
    batch_acts: Activations,
    /// A batch of one, for acting on images (the MLP on flat observations acts through
    /// [`forward_one`]).
    one_acts: Activations,
    /// The batch of [`Dqn::q_scale`]'s probe set (resized to it), apart from acting's buffers.
    probe_acts: Activations,
    /// The sum over every gradient step of its batch's mean `|TD target|`.
    td_target_sum: f64,
    times: TrainingTimes,
}

/// The scale of an agent's Q-values over a probe set of observations ([`Dqn::q_scale`]): the mean over
/// the observations of `max_a Q(s, a)`, for the online network and the target network. A Q-value far
/// beyond the discounted bound of the rewards (`r_max / (1 - gamma)`) is a learning instability.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QScale {
    /// Mean over the probe set of the online network's largest Q-value.
    pub online: f64,
    /// Mean over the probe set of the target network's largest Q-value.
    pub target: f64,
}

/// Where a [`Dqn`]'s training time went, summed over every training step since the agent was built (or
/// loaded): measured with [`Instant`], the monotonic clock, which Linux reads in user space (vDSO), so
/// timing a step costs a few tens of nanoseconds and no system call. Greedy episodes are not counted.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct TrainingTimes {
    /// Choosing epsilon-greedy actions (the Q-network's forward pass on one observation and the draw).
    pub act: Duration,
    /// Storing transitions in the replay buffer and sampling the batches.
    pub replay: Duration,
    /// The gradient steps (forward, backward, clipping, Adam) and the target network's updates.
    pub update: Duration,
}

/// What one episode did; the environment's own task metrics are read from the environment itself.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeReport {
    /// Index of the episode among this agent's training episodes (0-based); for evaluation episodes,
    /// the position in the seed list.
    pub episode: u64,
    /// The seed the environment was reset with.
    pub seed: u64,
    /// Steps taken.
    pub steps: u64,
    /// Sum of the rewards.
    pub episode_return: f64,
    /// Epsilon at the episode's first step (0 when greedy).
    pub epsilon: f64,
    /// Mean loss of the gradient steps made during the episode; `None` if there were none.
    pub mean_loss: Option<f64>,
    /// Mean over the episode's gradient steps of each batch's mean `|TD target|` (`r + gamma max_a'
    /// Q_target(s', a')`, or `r` when terminated): the scale the online network is pulled towards;
    /// `None` if there were no steps.
    pub mean_td_target: Option<f64>,
    /// Gradient steps made during the episode.
    pub updates: u64,
    /// The episode ended by the task itself.
    pub terminated: bool,
    /// The episode was cut by a time limit.
    pub truncated: bool,
    /// Wall-clock time of the episode, environment included.
    pub wall_time: Duration,
    /// Environment steps of the agent's whole training so far, this episode included.
    pub total_steps: u64,
}

impl Dqn {
    /// A fresh agent for observations of length `observation_len` and `num_actions` actions. The
    /// initial weights, the exploration and the replay sampling all follow from `seed`.
    pub fn new(
        observation_len: usize,
        num_actions: usize,
        config: &DqnConfig,
        seed: u64,
    ) -> Result<Self, Error> {
        config.validate()?;
        if !config.conv_layers.is_empty() || config.lstm.is_some() {
            return Err(Error::invalid(
                if config.lstm.is_some() {
                    "lstm"
                } else {
                    "conv_layers"
                },
                "convolutions and the LSTM need image observations: build the agent with \
                 Dqn::for_images and the observation's (channels, height, width)",
            ));
        }
        if observation_len == 0 {
            return Err(Error::shape("observation length (at least)", 1, 0));
        }
        if num_actions == 0 {
            return Err(Error::shape("number of actions (at least)", 1, 0));
        }
        check_size(observation_len, None, num_actions, config)?;
        let arch = Architecture::new(observation_len, &config.hidden_sizes, num_actions);
        let params = arch.init_params(&mut stream(seed, INIT_STREAM));
        Ok(Self::from_parts(config.clone(), arch, params, seed))
    }

    /// A fresh agent for observations that are `image = (channels, height, width)` stacked frames
    /// (channels first, flattened row-major), through the config's `conv_layers` (none is allowed: an
    /// MLP on the pixels) and then its dense layers. Seeded as [`Dqn::new`].
    pub fn for_images(
        image: (usize, usize, usize),
        num_actions: usize,
        config: &DqnConfig,
        seed: u64,
    ) -> Result<Self, Error> {
        config.validate()?;
        let Some(pixels) = image
            .0
            .checked_mul(image.1)
            .and_then(|n| n.checked_mul(image.2))
            .filter(|&n| n > 0)
        else {
            return Err(Error::shape("image size (at least)", 1, 0));
        };
        if num_actions == 0 {
            return Err(Error::shape("number of actions (at least)", 1, 0));
        }
        check_size(pixels, Some(image), num_actions, config)?;
        let arch = Architecture::for_images(
            image,
            &config.conv_layers,
            config.lstm,
            &config.hidden_sizes,
            num_actions,
        )?;
        let params = arch.init_params(&mut stream(seed, INIT_STREAM));
        Ok(Self::from_parts(config.clone(), arch, params, seed))
    }

    /// Assembles an agent from a built network; the caller has passed [`check_size`].
    pub(crate) fn from_parts(config: DqnConfig, arch: Architecture, params: Vec<f32>, seed: u64) -> Self {
        let widest = arch.sizes().iter().copied().max().unwrap_or(0);
        let observation_len = arch.input_len();
        Self {
            buffer: ReplayBuffer::new(observation_len, config.buffer_size),
            batch: Batch::default(),
            action_rng: stream(seed, ACTION_STREAM),
            replay_rng: stream(seed, REPLAY_STREAM),
            total_steps: 0,
            episodes: 0,
            decay_steps: 0,
            updates: 0,
            scratch: [vec![0.0; widest], vec![0.0; widest]],
            batch_acts: Activations::new(&arch, 0),
            one_acts: Activations::new(&arch, usize::from(arch.image().is_some())),
            probe_acts: Activations::new(&arch, 0),
            td_target_sum: 0.0,
            learner: Learner::new(arch, params, &config),
            config,
            times: TrainingTimes::default(),
        }
    }

    /// Where this agent's training time went so far (see [`TrainingTimes`]).
    pub fn training_times(&self) -> TrainingTimes {
        self.times
    }

    /// The settings.
    pub fn config(&self) -> &DqnConfig {
        &self.config
    }

    /// The image shape `(channels, height, width)` of the observations, for an agent built with
    /// [`Dqn::for_images`].
    pub fn image_shape(&self) -> Option<(usize, usize, usize)> {
        self.learner.arch.image()
    }

    /// Number of trainable parameters (of the online network).
    pub fn num_params(&self) -> usize {
        self.learner.arch.num_params()
    }

    /// Length of the observations the agent takes.
    pub fn observation_len(&self) -> usize {
        self.learner.arch.input_len()
    }

    /// Number of actions.
    pub fn num_actions(&self) -> usize {
        self.learner.arch.output_len()
    }

    /// Environment steps taken in training.
    pub fn total_steps(&self) -> u64 {
        self.total_steps
    }

    /// Training episodes completed.
    pub fn episodes(&self) -> u64 {
        self.episodes
    }

    /// Gradient steps made.
    pub fn updates(&self) -> u64 {
        self.updates
    }

    /// The kernel that runs the dense layers of the training step and of batched acting: for a plain
    /// MLP the fused one, on AVX-512 or else AVX2 with FMA where the CPU has either, else the generic one.
    pub fn kernel(&self) -> Kernel {
        self.learner.kernel()
    }

    /// Runs the training step and batched acting with `kernel` from now on (benchmarks compare the
    /// two; a kernel that cannot run this network on this CPU is refused with an error naming it).
    /// Single greedy actions ([`Dqn::act_greedy`]) keep their own path either way.
    pub fn set_kernel(&mut self, kernel: Kernel) -> Result<(), Error> {
        if self.learner.set_kernel(kernel) {
            Ok(())
        } else {
            Err(Error::invalid(
                "kernel",
                format!(
                    "{kernel:?} cannot run this network on this CPU (a fused kernel needs a plain MLP and \
                     its instruction set: AVX-512F, or AVX2 and FMA)"
                ),
            ))
        }
    }

    /// Floating-point operations of one gradient step ([`Dqn::train_on_batch`]) on a batch of
    /// `batch` rows, counting the dense layers' matrix products only, a multiply-add as 2: with dense
    /// widths `n_0 (observation), n_1, ..., n_L (actions)`, `P = sum_l n_l n_(l+1)` multiply-adds per
    /// row and pass, the step makes
    ///
    /// `2 batch (F P + 2 P - n_0 n_1)` FLOP,
    ///
    /// `F` forward passes (the target network on `s'` and the online one on `s`, plus the online
    /// one on `s'` with double DQN: `F = 2` or `3`) and the backward pass, which computes every
    /// weight gradient (`P`) and every input gradient but the observation's (`P - n_0 n_1`). Biases,
    /// ReLU, the loss, the clip and Adam (`O(parameters + batch x width)`, about 2% here) are not
    /// counted. For the paper's 14 -> 128 -> 128 -> 5 network and batch 64: 9.40 MFLOP. The
    /// convolutions and the LSTM of an image agent are not counted either (this is its MLP's part).
    pub fn update_flops(&self, batch: usize) -> f64 {
        update_flops(self.learner.arch.sizes(), batch, self.config.double_dqn)
    }

    /// The mean `|TD target|` over the batch of the last gradient step (0 before any).
    pub fn last_td_target(&self) -> f64 {
        f64::from(self.learner.last_td_target)
    }

    /// The replay buffer.
    pub fn replay_buffer(&self) -> &ReplayBuffer {
        &self.buffer
    }

    /// The online network's parameters, flat: for each layer its `(out, in)` row-major weight, then
    /// its bias.
    pub fn parameters(&self) -> &[f32] {
        &self.learner.online
    }

    /// The target network's parameters, in the layout of [`Dqn::parameters`].
    pub fn target_parameters(&self) -> &[f32] {
        &self.learner.target
    }

    /// Epsilon for the next training step.
    pub fn epsilon(&self) -> f64 {
        self.config.epsilon.value(self.episodes, self.decay_steps)
    }

    fn check_action(&self, action: usize) -> Result<(), Error> {
        if action >= self.num_actions() {
            return Err(Error::shape(
                "action (number of actions)",
                self.num_actions(),
                action + 1,
            ));
        }
        Ok(())
    }

    fn check_observation(&self, observation: &[f32]) -> Result<(), Error> {
        if observation.len() != self.observation_len() {
            return Err(Error::shape(
                "observation",
                self.observation_len(),
                observation.len(),
            ));
        }
        Ok(())
    }

    /// The online network's Q-values for one observation.
    pub fn q_values(&mut self, observation: &[f32]) -> Result<&[f32], Error> {
        self.check_observation(observation)?;
        if self.learner.arch.image().is_some() {
            self.one_acts.input_mut().copy_from_slice(observation);
            self.learner.online_q_batch(&mut self.one_acts)?;
            return Ok(self.one_acts.output());
        }
        Ok(forward_one(
            &self.learner.arch,
            &self.learner.online,
            observation,
            &mut self.scratch,
        ))
    }

    /// The scale of the Q-values over `probe`, whole observations one after another
    /// ([`Dqn::observation_len`] values each, at least one): the mean over them of the online and of the
    /// target network's largest Q-value ([`QScale`]), by a batched forward pass of the training step's
    /// kernel ([`Dqn::kernel`]). Reads the networks only: no random draw, nothing the agent does
    /// afterwards changes.
    pub fn q_scale(&mut self, probe: &[f32]) -> Result<QScale, Error> {
        let n = self.observation_len();
        if probe.is_empty() || !probe.len().is_multiple_of(n) {
            return Err(Error::shape(
                "probe observations (a whole number of observations, at least one)",
                n * probe.len().div_ceil(n).max(1),
                probe.len(),
            ));
        }
        let rows = probe.len() / n;
        if self.probe_acts.batch != rows || self.probe_acts.kernel() != self.learner.kernel() {
            self.probe_acts = Activations::with_kernel(&self.learner.arch, rows, self.learner.kernel());
        }
        let (online, target) = self.learner.mean_max_q(probe, &mut self.probe_acts)?;
        Ok(QScale { online, target })
    }

    /// The greedy action (largest Q-value, the first on ties).
    pub fn act_greedy(&mut self, observation: &[f32]) -> Result<usize, Error> {
        Ok(argmax(self.q_values(observation)?))
    }

    /// An epsilon-greedy action at the current epsilon, drawn from the agent's action stream. Acting
    /// does not count as a step; [`Dqn::observe`] does.
    pub fn act(&mut self, observation: &[f32]) -> Result<usize, Error> {
        let epsilon = self.epsilon();
        self.act_with_epsilon(observation, epsilon)
    }

    fn act_with_epsilon(&mut self, observation: &[f32], epsilon: f64) -> Result<usize, Error> {
        self.check_observation(observation)?;
        // One uniform draw per action choice, whatever the outcome, keeps the stream aligned.
        if self.action_rng.random::<f64>() < epsilon {
            Ok(self.action_rng.random_range(0..self.num_actions()))
        } else {
            self.act_greedy(observation)
        }
    }

    /// Greedy actions for several observations at once (`observations` is `actions.len()` rows of
    /// [`Dqn::observation_len`]), through one batched forward pass. The batched product sums in another
    /// order than [`Dqn::act_greedy`], so the two can differ only where two Q-values agree to about
    /// 1e-6.
    pub fn act_greedy_batch(&mut self, observations: &[f32], actions: &mut [usize]) -> Result<(), Error> {
        let rows = actions.len();
        let n = self.observation_len();
        if observations.len() != rows * n {
            return Err(Error::shape("batched observations", rows * n, observations.len()));
        }
        if self.batch_acts.batch != rows || self.batch_acts.kernel() != self.learner.kernel() {
            self.batch_acts = Activations::with_kernel(&self.learner.arch, rows, self.learner.kernel());
        }
        self.batch_acts.input_mut().copy_from_slice(observations);
        self.learner.online_q_batch(&mut self.batch_acts)?;
        let n_act = self.num_actions();
        for (action, q) in actions
            .iter_mut()
            .zip(self.batch_acts.output().chunks_exact(n_act))
        {
            *action = argmax(q);
        }
        Ok(())
    }

    /// Epsilon-greedy actions for several observations at once, at the current epsilon.
    pub fn act_batch(&mut self, observations: &[f32], actions: &mut [usize]) -> Result<(), Error> {
        self.act_greedy_batch(observations, actions)?;
        let epsilon = self.epsilon();
        let n_act = self.num_actions();
        for action in actions.iter_mut() {
            if self.action_rng.random::<f64>() < epsilon {
                *action = self.action_rng.random_range(0..n_act);
            }
        }
        Ok(())
    }

    /// Records one training step `(observation, action, step.reward, next_observation,
    /// step.terminated)`, counts it, and runs the gradient steps and target update that fall due
    /// (CleanRL's schedule). Returns the losses' sum and count of the gradient steps made.
    pub fn observe(
        &mut self,
        observation: &[f32],
        action: usize,
        step: EnvStep,
        next_observation: &[f32],
    ) -> Result<(f64, u64), Error> {
        self.check_action(action)?;
        let started = Instant::now();
        self.buffer.push(
            observation,
            action,
            step.reward,
            next_observation,
            step.terminated,
        )?;
        self.times.replay += started.elapsed();
        self.total_steps += 1;
        if self.episodes >= self.config.epsilon.exploration_episodes {
            self.decay_steps += 1;
        }
        let mut losses = (0.0, 0);
        if self.total_steps <= self.config.learning_starts {
            return Ok(losses);
        }
        if self.total_steps.is_multiple_of(self.config.train_frequency) {
            for _ in 0..self.config.gradient_steps {
                let sampling = Instant::now();
                self.buffer
                    .sample(self.config.batch_size, &mut self.replay_rng, &mut self.batch);
                let updating = Instant::now();
                self.times.replay += updating - sampling;
                let loss = self.learner.update(&self.batch);
                self.times.update += updating.elapsed();
                let loss = loss?;
                self.count_update();
                losses.0 += loss as f64;
                losses.1 += 1;
            }
        }
        let (TargetUpdate::Hard { every_steps } | TargetUpdate::Polyak { every_steps, .. }) =
            self.config.target_update;
        if self.total_steps.is_multiple_of(every_steps) {
            let updating = Instant::now();
            self.learner.update_target(self.config.target_update);
            self.times.update += updating.elapsed();
        }
        Ok(losses)
    }

    /// Transitions in the replay buffer (at most its capacity).
    pub fn replay_len(&self) -> usize {
        self.buffer.len()
    }

    /// As [`Dqn::observe`] for one environment step with counterfactual experience
    /// ([`DqnConfig::counterfactual`]): stores every experience of `counterfactuals` (the action is the
    /// step's own) instead of the one transition, then counts the step and runs what falls due once.
    pub fn observe_counterfactuals(
        &mut self,
        action: usize,
        counterfactuals: &Counterfactuals,
    ) -> Result<(f64, u64), Error> {
        let Some((first, reward, first_next, terminated)) = counterfactuals.get(0) else {
            return Err(Error::shape(
                "counterfactual experiences per step (at least)",
                1,
                0,
            ));
        };
        self.check_action(action)?;
        let started = Instant::now();
        for (o, r, next, t) in (1..counterfactuals.len()).filter_map(|i| counterfactuals.get(i)) {
            self.buffer.push(o, action, r, next, t)?;
        }
        self.times.replay += started.elapsed();
        let step = EnvStep {
            reward,
            terminated,
            truncated: false,
        };
        self.observe(first, action, step, first_next)
    }

    /// One gradient step on `batch` (what [`Dqn::observe`] does when an update falls due); returns the
    /// loss before the step. For benchmarks and tests.
    pub fn train_on_batch(&mut self, batch: &Batch) -> Result<f32, Error> {
        let loss = self.learner.update(batch)?;
        self.count_update();
        Ok(loss)
    }

    /// Counts a gradient step just made and adds its batch's mean `|TD target|` to the sum.
    fn count_update(&mut self) {
        self.updates += 1;
        self.td_target_sum += f64::from(self.learner.last_td_target);
    }

    /// Copies or mixes the online weights into the target network by the configured rule.
    pub fn update_target(&mut self) {
        self.learner.update_target(self.config.target_update);
    }

    fn check_env<E: Environment>(&self, env: &E) -> Result<(), Error> {
        if env.observation_len() != self.observation_len() {
            return Err(Error::shape(
                "environment observation length",
                self.observation_len(),
                env.observation_len(),
            ));
        }
        if env.num_actions() != self.num_actions() {
            return Err(Error::shape(
                "environment number of actions",
                self.num_actions(),
                env.num_actions(),
            ));
        }
        Ok(())
    }

    /// Plays one episode of `env` from `seed` through the one episode loop ([`play_episode`]): in
    /// [`Mode::Train`] epsilon-greedy, storing every transition and learning on schedule (the episode
    /// counts as a training episode); in [`Mode::Greedy`] greedy, without exploring or learning (the
    /// agent's state is unchanged). `watch` sees the environment after the reset and after every step, and
    /// may stop the episode early. The environment must end every episode (terminated or truncated).
    /// Afterwards `env` still holds the episode's final state for the caller's metrics.
    pub fn play<E: Environment>(
        &mut self,
        env: &mut E,
        seed: u64,
        mode: Mode,
        watch: impl FnMut(&E) -> ControlFlow<()>,
    ) -> Result<EpisodeReport, Error> {
        self.check_env(env)?;
        let td_before = self.td_target_sum;
        let (played, epsilon, episode) = match mode {
            Mode::Train => {
                let epsilon = self.epsilon();
                let played = play_episode(env, seed, &mut Learning(self), watch)?;
                self.episodes += 1;
                (played, epsilon, self.episodes - 1)
            }
            Mode::Greedy => (play_episode(env, seed, &mut Greedy(self), watch)?, 0.0, 0),
        };
        Ok(EpisodeReport {
            episode,
            seed,
            steps: played.steps,
            episode_return: played.episode_return,
            epsilon,
            mean_loss: played.mean_loss(),
            mean_td_target: (played.updates > 0)
                .then(|| (self.td_target_sum - td_before) / played.updates as f64),
            updates: played.updates,
            terminated: played.terminated,
            truncated: played.truncated,
            wall_time: played.wall_time,
            total_steps: self.total_steps,
        })
    }

    /// The agent's greedy policy as a [`Controller`] for [`play_episode`], for an environment that
    /// [`Dqn::play`] cannot take (one the caller adapts); it neither explores nor learns.
    pub fn greedy(&mut self) -> Greedy<'_> {
        Greedy(self)
    }

    /// One training episode ([`Dqn::play`] in [`Mode::Train`], watching nothing).
    pub fn run_episode<E: Environment>(&mut self, env: &mut E, seed: u64) -> Result<EpisodeReport, Error> {
        self.play(env, seed, Mode::Train, |_| ControlFlow::Continue(()))
    }

    /// One greedy episode per seed ([`Dqn::play`] in [`Mode::Greedy`]); each report's `episode` is its
    /// position in `seeds`. The agent's state is unchanged.
    pub fn evaluate<E: Environment>(
        &mut self,
        env: &mut E,
        seeds: &[u64],
    ) -> Result<Vec<EpisodeReport>, Error> {
        let mut reports = Vec::with_capacity(seeds.len());
        for (i, &seed) in seeds.iter().enumerate() {
            let mut report = self.play(env, seed, Mode::Greedy, |_| ControlFlow::Continue(()))?;
            report.episode = i as u64;
            reports.push(report);
        }
        Ok(reports)
    }
}

/// How [`Dqn::play`] acts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// Epsilon-greedy at the current epsilon, learning from every step: a training episode.
    Train,
    /// The greedy policy, without exploring or learning.
    Greedy,
}

/// The DQN as a learning [`Controller`]: epsilon-greedy actions, [`Dqn::observe`] on every step.
struct Learning<'a>(&'a mut Dqn);

impl Controller for Learning<'_> {
    fn act(&mut self, observation: &[f32]) -> Result<usize, Error> {
        let started = Instant::now();
        let epsilon = self.0.epsilon();
        let action = self.0.act_with_epsilon(observation, epsilon);
        self.0.times.act += started.elapsed();
        action
    }

    fn learn(
        &mut self,
        observation: &[f32],
        action: usize,
        step: EnvStep,
        next_observation: &[f32],
    ) -> Result<(f64, u64), Error> {
        self.0.observe(observation, action, step, next_observation)
    }

    fn learn_step(
        &mut self,
        observation: &[f32],
        action: usize,
        step: EnvStep,
        next_observation: &[f32],
        counterfactuals: Option<&Counterfactuals>,
    ) -> Result<(f64, u64), Error> {
        match (self.0.config.counterfactual, counterfactuals) {
            (false, _) => self.0.observe(observation, action, step, next_observation),
            (true, Some(c)) => self.0.observe_counterfactuals(action, c),
            (true, None) => Err(ErrorKind::InvalidConfig {
                field: "counterfactual".to_string(),
                message: "counterfactual experience needs an environment that offers it (a task under a \
                          reward machine with its phase observed)"
                    .to_string(),
                location: None,
            }
            .into()),
        }
    }
}

/// The DQN's greedy policy as a [`Controller`] that does not learn ([`Dqn::greedy`]).
#[derive(Debug)]
pub struct Greedy<'a>(&'a mut Dqn);

impl Controller for Greedy<'_> {
    fn act(&mut self, observation: &[f32]) -> Result<usize, Error> {
        self.0.act_greedy(observation)
    }
}
