//! A convolutional Q-network for pixel observations (seed 001's camera agent): stacked grayscale
//! frames `(frames, height, width)` through `candle_nn::Conv2d` layers with ReLU, then fully connected
//! layers to one Q-value per action; trained with the same DQN schedule as [`crate::Dqn`] (replay,
//! epsilon, target network, Huber loss, global-norm clip, Adam). Written the straightforward candle way,
//! like [`crate::CandleReference`]: autograd and `candle_nn::AdamW`.
//!
//! The seed's network puts a batch norm after each convolution; it is left out here (in a DQN it needs
//! separate train and act statistics, and the target network's would lag), so the layers are
//! convolution + ReLU.

use std::path::Path;

use candle_core::{D, DType, Device, Module, Tensor, Var};
use candle_nn::{AdamW, Conv2d, Conv2dConfig, Linear, Optimizer, ParamsAdamW};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::config::{DqnConfig, TargetUpdate};
use crate::dqn::{EpisodeReport, stream};
use crate::env::Environment;
use crate::error::{Error, ErrorKind};
use crate::replay::{Batch, ReplayBuffer};

const INIT_STREAM: u64 = 0;
const ACTION_STREAM: u64 = 1;
const REPLAY_STREAM: u64 = 2;

/// One convolution: `channels` output channels, a square `kernel`, a `stride`, no padding.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConvLayer {
    /// Output channels.
    pub channels: usize,
    /// Kernel side (pixels).
    pub kernel: usize,
    /// Stride (pixels).
    pub stride: usize,
}

/// The convolutional agent's settings (RON): the convolutions, then the DQN settings, whose
/// `hidden_sizes` are the fully connected layers after the convolutions (empty: straight to the
/// Q-values).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConvDqnConfig {
    /// The convolutions, input first.
    pub conv_layers: Vec<ConvLayer>,
    /// Everything else, as for the MLP agent.
    pub dqn: DqnConfig,
}

impl ConvDqnConfig {
    /// Parses a config from RON text; `origin` (a file name) is quoted in errors.
    pub fn from_ron_str(src: &str, origin: &str) -> Result<Self, Error> {
        let config: ConvDqnConfig = ron::from_str(src).map_err(|e| {
            Error::from(ErrorKind::ConfigSyntax {
                origin: origin.to_string(),
                line: e.span.start.line,
                column: e.span.start.col,
                message: e.code.to_string(),
            })
        })?;
        // The MLP's rule that `hidden_sizes` is non-empty does not apply: after convolutions an empty
        // list means a linear head.
        let mut checked = config.dqn.clone();
        if checked.hidden_sizes.is_empty() {
            checked.hidden_sizes = vec![1];
        }
        checked.validate()?;
        if config.conv_layers.is_empty() {
            return Err(Error::invalid(
                "conv_layers",
                format!("must list at least one convolution (in {origin})"),
            ));
        }
        for layer in &config.conv_layers {
            if layer.channels == 0 || layer.kernel == 0 || layer.stride == 0 {
                return Err(Error::invalid(
                    "conv_layers",
                    format!("channels, kernel and stride must be at least 1 (got {layer:?} in {origin})"),
                ));
            }
        }
        Ok(config)
    }

    /// Reads and parses a RON config file.
    pub fn from_path(path: impl AsRef<Path>) -> Result<Self, Error> {
        let path = path.as_ref();
        let src = std::fs::read_to_string(path).map_err(|source| {
            Error::from(ErrorKind::Io {
                path: path.to_path_buf(),
                source,
            })
        })?;
        Self::from_ron_str(&src, &path.display().to_string())
    }
}

struct Layer {
    weight: Var,
    bias: Var,
    stride: usize,
}

/// A DQN whose Q-network is convolutional. Acting, storing and the learning schedule follow
/// [`crate::Dqn`]; every random stream follows from the seed.
pub struct ConvDqn {
    config: ConvDqnConfig,
    input: (usize, usize, usize),
    num_actions: usize,
    convs: Vec<Layer>,
    fcs: Vec<Layer>,
    target: Vec<(Tensor, Tensor)>,
    optimizer: AdamW,
    buffer: ReplayBuffer,
    batch: Batch,
    action_rng: ChaCha8Rng,
    replay_rng: ChaCha8Rng,
    total_steps: u64,
    episodes: u64,
    decay_steps: u64,
    updates: u64,
    current: Vec<f32>,
}

impl std::fmt::Debug for ConvDqn {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ConvDqn")
            .field("input", &self.input)
            .field("num_actions", &self.num_actions)
            .field("conv_layers", &self.config.conv_layers)
            .finish()
    }
}

/// PyTorch's default initialisation for both layer kinds: weights and biases uniform in
/// `+-1/sqrt(fan_in)`.
fn uniform_var(rng: &mut ChaCha8Rng, shape: &[usize], fan_in: usize) -> Result<Var, Error> {
    let bound = 1.0 / (fan_in as f32).sqrt();
    let n: usize = shape.iter().product();
    let values: Vec<f32> = (0..n).map(|_| rng.random_range(-bound..bound)).collect();
    Ok(Var::from_vec(values, shape, &Device::Cpu)?)
}

impl ConvDqn {
    /// A fresh agent for observations of shape `(frames, height, width)` (channels first, as
    /// `Pixels` observations are laid out) and `num_actions` actions.
    pub fn new(
        input: (usize, usize, usize),
        num_actions: usize,
        config: &ConvDqnConfig,
        seed: u64,
    ) -> Result<Self, Error> {
        let (mut channels, mut h, mut w) = input;
        if channels == 0 || h == 0 || w == 0 || num_actions == 0 {
            return Err(Error::invalid(
                "input",
                format!(
                    "frames, height, width and actions must be at least 1 (got {input:?}, {num_actions})"
                ),
            ));
        }
        let mut rng = stream(seed, INIT_STREAM);
        let mut convs = Vec::new();
        for layer in &config.conv_layers {
            if layer.kernel > h || layer.kernel > w {
                return Err(Error::invalid(
                    "conv_layers",
                    format!("a {0}x{0} kernel does not fit a {h}x{w} input", layer.kernel),
                ));
            }
            let fan_in = channels * layer.kernel * layer.kernel;
            convs.push(Layer {
                weight: uniform_var(
                    &mut rng,
                    &[layer.channels, channels, layer.kernel, layer.kernel],
                    fan_in,
                )?,
                bias: uniform_var(&mut rng, &[layer.channels], fan_in)?,
                stride: layer.stride,
            });
            channels = layer.channels;
            h = (h - layer.kernel) / layer.stride + 1;
            w = (w - layer.kernel) / layer.stride + 1;
        }
        let mut width = channels * h * w;
        let mut fcs = Vec::new();
        for &out in config
            .dqn
            .hidden_sizes
            .iter()
            .chain(std::iter::once(&num_actions))
        {
            fcs.push(Layer {
                weight: uniform_var(&mut rng, &[out, width], width)?,
                bias: uniform_var(&mut rng, &[out], width)?,
                stride: 1,
            });
            width = out;
        }
        let vars: Vec<Var> = convs
            .iter()
            .chain(&fcs)
            .flat_map(|l| [l.weight.clone(), l.bias.clone()])
            .collect();
        let d = &config.dqn;
        let optimizer = AdamW::new(
            vars,
            ParamsAdamW {
                lr: d.learning_rate,
                beta1: d.adam_beta1,
                beta2: d.adam_beta2,
                eps: d.adam_eps,
                // Plain Adam, as the MLP agent.
                weight_decay: 0.0,
            },
        )?;
        let observation_len = input.0 * input.1 * input.2;
        let mut agent = Self {
            config: config.clone(),
            input,
            num_actions,
            convs,
            fcs,
            target: Vec::new(),
            optimizer,
            buffer: ReplayBuffer::new(observation_len, d.buffer_size),
            batch: Batch::default(),
            action_rng: stream(seed, ACTION_STREAM),
            replay_rng: stream(seed, REPLAY_STREAM),
            total_steps: 0,
            episodes: 0,
            decay_steps: 0,
            updates: 0,
            current: Vec::with_capacity(observation_len),
        };
        agent.copy_target()?;
        Ok(agent)
    }

    /// The observation length, `frames * height * width`.
    pub fn observation_len(&self) -> usize {
        self.input.0 * self.input.1 * self.input.2
    }

    /// The number of actions.
    pub fn num_actions(&self) -> usize {
        self.num_actions
    }

    /// Gradient steps taken.
    pub fn updates(&self) -> u64 {
        self.updates
    }

    /// Epsilon for the next training step.
    pub fn epsilon(&self) -> f64 {
        self.config.dqn.epsilon.value(self.episodes, self.decay_steps)
    }

    /// The number of trainable parameters.
    pub fn num_params(&self) -> usize {
        self.convs
            .iter()
            .chain(&self.fcs)
            .map(|l| l.weight.elem_count() + l.bias.elem_count())
            .sum()
    }

    fn forward(&self, layers: &[(Tensor, Tensor)], x: &Tensor) -> Result<Tensor, Error> {
        let mut x = x.clone();
        let n_conv = self.convs.len();
        for (i, (w, b)) in layers.iter().enumerate() {
            if i < n_conv {
                let conv = Conv2d::new(
                    w.clone(),
                    Some(b.clone()),
                    Conv2dConfig {
                        stride: self.convs[i].stride,
                        ..Conv2dConfig::default()
                    },
                );
                x = conv.forward(&x)?.relu()?;
                if i + 1 == n_conv {
                    x = x.flatten_from(1)?;
                }
            } else {
                x = Linear::new(w.clone(), Some(b.clone())).forward(&x)?;
                if i + 1 < layers.len() {
                    x = x.relu()?;
                }
            }
        }
        Ok(x)
    }

    fn online_layers(&self) -> Vec<(Tensor, Tensor)> {
        self.convs
            .iter()
            .chain(&self.fcs)
            .map(|l| (l.weight.as_tensor().clone(), l.bias.as_tensor().clone()))
            .collect()
    }

    fn images(&self, data: &[f32], rows: usize) -> Result<Tensor, Error> {
        let (c, h, w) = self.input;
        Ok(Tensor::from_slice(data, (rows, c, h, w), &Device::Cpu)?)
    }

    /// The online network's Q-values for one observation.
    pub fn q_values(&self, observation: &[f32]) -> Result<Vec<f32>, Error> {
        if observation.len() != self.observation_len() {
            return Err(Error::shape(
                "observation",
                self.observation_len(),
                observation.len(),
            ));
        }
        let x = self.images(observation, 1)?;
        Ok(self
            .forward(&self.online_layers(), &x)?
            .flatten_all()?
            .to_vec1::<f32>()?)
    }

    /// The greedy action (largest Q-value, the first on ties).
    pub fn act_greedy(&self, observation: &[f32]) -> Result<usize, Error> {
        let q = self.q_values(observation)?;
        let mut best = 0;
        for (i, &v) in q.iter().enumerate() {
            if v > q[best] {
                best = i;
            }
        }
        Ok(best)
    }

    fn act(&mut self, observation: &[f32], epsilon: f64) -> Result<usize, Error> {
        // One uniform draw per choice keeps the stream aligned, as the MLP agent does.
        if self.action_rng.random::<f64>() < epsilon {
            Ok(self.action_rng.random_range(0..self.num_actions))
        } else {
            self.act_greedy(observation)
        }
    }

    /// One gradient step on `batch`; returns the loss before the step.
    pub fn train_on_batch(&mut self, batch: &Batch) -> Result<f32, Error> {
        let b = batch.len();
        let dev = &Device::Cpu;
        let d = self.config.dqn.clone();
        let obs = self.images(&batch.observations, b)?;
        let next_obs = self.images(&batch.next_observations, b)?;
        let actions = Tensor::from_slice(&batch.actions, (b, 1), dev)?;
        let rewards = Tensor::from_slice(&batch.rewards, b, dev)?;
        let not_done: Vec<f32> = batch
            .terminated
            .iter()
            .map(|&t| f32::from(u8::from(!t)))
            .collect();
        let not_done = Tensor::from_slice(&not_done, b, dev)?;
        let next_q = self.forward(&self.target, &next_obs)?;
        let next_value = if d.double_dqn {
            let online_next = self.forward(&self.online_layers(), &next_obs)?.detach();
            let best = online_next.argmax_keepdim(D::Minus1)?;
            next_q.gather(&best, 1)?.squeeze(1)?
        } else {
            next_q.max(1)?
        };
        let target = (rewards + (next_value * not_done)?.affine(d.gamma, 0.0)?)?.detach();
        let q = self
            .forward(&self.online_layers(), &obs)?
            .gather(&actions, 1)?
            .squeeze(1)?;
        let loss = candle_nn::loss::huber(&q, &target, d.huber_delta)?;
        let mut grads = loss.backward()?;
        if let Some(max_norm) = d.max_grad_norm {
            let vars: Vec<&Var> = self
                .convs
                .iter()
                .chain(&self.fcs)
                .flat_map(|l| [&l.weight, &l.bias])
                .collect();
            let mut total = 0.0f64;
            for var in &vars {
                if let Some(g) = grads.get(var.as_tensor()) {
                    total += g.sqr()?.sum_all()?.to_dtype(DType::F64)?.to_scalar::<f64>()?;
                }
            }
            let coef = max_norm / (total.sqrt() + 1e-6);
            if coef < 1.0 {
                for var in &vars {
                    if let Some(g) = grads.get(var.as_tensor()) {
                        let scaled = g.affine(coef, 0.0)?;
                        grads.insert(var.as_tensor(), scaled);
                    }
                }
            }
        }
        self.optimizer.step(&grads)?;
        self.updates += 1;
        Ok(loss.to_scalar::<f32>()?)
    }

    fn copy_target(&mut self) -> Result<(), Error> {
        let online = self.online_layers();
        let mut next = Vec::with_capacity(online.len());
        for (i, (w, b)) in online.iter().enumerate() {
            let pair = match (self.config.dqn.target_update, self.target.get(i)) {
                (TargetUpdate::Polyak { tau, .. }, Some((tw, tb))) => (
                    ((w * tau)? + (tw * (1.0 - tau))?)?,
                    ((b * tau)? + (tb * (1.0 - tau))?)?,
                ),
                _ => (w.copy()?, b.copy()?),
            };
            next.push(pair);
        }
        self.target = next;
        Ok(())
    }

    /// Runs one training episode in `env`, reset with `seed`: epsilon-greedy acting, storing every
    /// transition, learning on [`crate::Dqn`]'s schedule.
    pub fn run_episode<E: Environment>(&mut self, env: &mut E, seed: u64) -> Result<EpisodeReport, Error> {
        if env.observation_len() != self.observation_len() || env.num_actions() != self.num_actions {
            return Err(Error::shape(
                "environment observation length",
                self.observation_len(),
                env.observation_len(),
            ));
        }
        let start = std::time::Instant::now();
        env.reset(seed).map_err(|e| Error::environment("reset", e))?;
        let first_epsilon = self.epsilon();
        let (mut steps, mut episode_return, mut loss_sum, mut updates) = (0u64, 0.0f64, 0.0f64, 0u64);
        let mut current = std::mem::take(&mut self.current);
        let outcome = loop {
            current.clear();
            current.extend_from_slice(env.observation());
            let epsilon = self.epsilon();
            let action = match self.act(&current, epsilon) {
                Ok(a) => a,
                Err(e) => break Err(e),
            };
            let step = match env.step(action) {
                Ok(s) => s,
                Err(e) => break Err(Error::environment("step", e)),
            };
            steps += 1;
            episode_return += f64::from(step.reward);
            if let Err(e) =
                self.buffer
                    .push(&current, action, step.reward, env.observation(), step.terminated)
            {
                break Err(e);
            }
            match self.after_step() {
                Ok(Some(loss)) => {
                    loss_sum += f64::from(loss);
                    updates += 1;
                }
                Ok(None) => {}
                Err(e) => break Err(e),
            }
            if step.terminated || step.truncated {
                break Ok((step.terminated, step.truncated));
            }
        };
        self.current = current;
        let (terminated, truncated) = outcome?;
        let report = EpisodeReport {
            episode: self.episodes,
            seed,
            steps,
            episode_return,
            epsilon: first_epsilon,
            mean_loss: (updates > 0).then(|| loss_sum / updates as f64),
            updates,
            terminated,
            truncated,
            wall_time: start.elapsed(),
            total_steps: self.total_steps,
        };
        self.episodes += 1;
        Ok(report)
    }

    /// Counts a stored step and runs the update and target copy that fall due.
    fn after_step(&mut self) -> Result<Option<f32>, Error> {
        let d = self.config.dqn.clone();
        self.total_steps += 1;
        if self.episodes >= d.epsilon.exploration_episodes {
            self.decay_steps += 1;
        }
        if self.total_steps <= d.learning_starts {
            return Ok(None);
        }
        let mut loss = None;
        if self.total_steps.is_multiple_of(d.train_frequency) {
            for _ in 0..d.gradient_steps {
                let mut batch = std::mem::take(&mut self.batch);
                self.buffer.sample(d.batch_size, &mut self.replay_rng, &mut batch);
                let l = self.train_on_batch(&batch);
                self.batch = batch;
                loss = Some(l?);
            }
        }
        let (TargetUpdate::Hard { every_steps } | TargetUpdate::Polyak { every_steps, .. }) = d.target_update;
        if self.total_steps.is_multiple_of(every_steps) {
            self.copy_target()?;
        }
        Ok(loss)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{Decay, EpsilonSchedule};
    use crate::env::EnvStep;

    fn config(conv_layers: Vec<ConvLayer>, hidden: Vec<usize>) -> ConvDqnConfig {
        ConvDqnConfig {
            conv_layers,
            dqn: DqnConfig {
                hidden_sizes: hidden,
                learning_rate: 3e-3,
                batch_size: 32,
                buffer_size: 2_000,
                learning_starts: 100,
                train_frequency: 1,
                target_update: TargetUpdate::Hard { every_steps: 50 },
                epsilon: EpsilonSchedule {
                    exploration_episodes: 0,
                    start: 1.0,
                    end: 0.05,
                    decay: Decay::Linear { steps: 300 },
                },
                ..DqnConfig::default()
            },
        }
    }

    fn layer(channels: usize, kernel: usize, stride: usize) -> ConvLayer {
        ConvLayer {
            channels,
            kernel,
            stride,
        }
    }

    #[test]
    fn the_seed_sized_network_has_the_hand_counted_parameters() {
        // 4 x 64 x 64 -> 16 x 30 x 30 -> 32 x 13 x 13 -> 32 x 5 x 5 = 800 -> 5 Q-values.
        // conv1 16*4*25 + 16 = 1616, conv2 32*16*25 + 32 = 12832, conv3 32*32*25 + 32 = 25632,
        // head 800*5 + 5 = 4005: 44085.
        let c = config(vec![layer(16, 5, 2), layer(32, 5, 2), layer(32, 5, 2)], vec![]);
        let agent = ConvDqn::new((4, 64, 64), 5, &c, 0).unwrap();
        assert_eq!(agent.num_params(), 44_085);
        assert_eq!(agent.q_values(&vec![0.5; 4 * 64 * 64]).unwrap().len(), 5);
        assert!(
            agent.q_values(&[0.0; 10]).is_err(),
            "a wrong-sized observation is an error"
        );
        let too_big = config(vec![layer(4, 9, 1)], vec![]);
        assert!(ConvDqn::new((1, 8, 8), 2, &too_big, 0).is_err());
    }

    #[test]
    fn the_same_seed_gives_the_same_network_and_another_seed_another() {
        let c = config(vec![layer(4, 3, 1)], vec![8]);
        let obs: Vec<f32> = (0..64).map(|i| i as f32 / 64.0).collect();
        let a = ConvDqn::new((1, 8, 8), 2, &c, 7).unwrap().q_values(&obs).unwrap();
        let b = ConvDqn::new((1, 8, 8), 2, &c, 7).unwrap().q_values(&obs).unwrap();
        let other = ConvDqn::new((1, 8, 8), 2, &c, 8).unwrap().q_values(&obs).unwrap();
        assert_eq!(a, b);
        assert_ne!(a, other);
    }

    /// One-step episodes: an 8 x 8 image with one bright pixel in the left or the right half; action 0
    /// is right for the left half, action 1 for the right. Reward 1 when right, 0 otherwise.
    struct Halves {
        obs: Vec<f32>,
        left: bool,
    }

    impl Environment for Halves {
        type Error = std::convert::Infallible;
        fn observation_len(&self) -> usize {
            64
        }
        fn num_actions(&self) -> usize {
            2
        }
        fn reset(&mut self, seed: u64) -> Result<(), Self::Error> {
            let mut rng = stream(seed, 9);
            let row = rng.random_range(0..8);
            let col = rng.random_range(0..4);
            self.left = rng.random::<bool>();
            self.obs.fill(0.0);
            self.obs[row * 8 + if self.left { col } else { 4 + col }] = 1.0;
            Ok(())
        }
        fn observation(&self) -> &[f32] {
            &self.obs
        }
        fn step(&mut self, action: usize) -> Result<EnvStep, Self::Error> {
            let right = (action == 0) == self.left;
            Ok(EnvStep {
                reward: f32::from(u8::from(right)),
                terminated: true,
                truncated: false,
            })
        }
    }

    #[test]
    fn it_learns_which_half_of_the_image_is_lit() {
        let c = config(vec![layer(4, 3, 1)], vec![16]);
        let mut agent = ConvDqn::new((1, 8, 8), 2, &c, 3).unwrap();
        let mut env = Halves {
            obs: vec![0.0; 64],
            left: true,
        };
        for episode in 0..600 {
            agent.run_episode(&mut env, episode).unwrap();
        }
        assert!(agent.updates() > 400);
        let mut correct = 0;
        for seed in 10_000..10_100 {
            env.reset(seed).unwrap();
            let action = agent.act_greedy(env.observation()).unwrap();
            correct += usize::from((action == 0) == env.left);
        }
        assert!(correct >= 95, "{correct}/100 greedy choices right");
    }
}

#[cfg(test)]
mod file_tests {
    use super::*;

    #[test]
    fn the_shipped_cnn_settings_load_and_build_the_seed_sized_network() {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../scenarios/agents/seed001/cnn.ron"
        );
        let config = ConvDqnConfig::from_path(path).unwrap();
        assert_eq!(config.conv_layers.len(), 3);
        assert_eq!(
            ConvDqn::new((4, 64, 64), 5, &config, 0).unwrap().num_params(),
            44_085
        );
        let bad = "(conv_layers: [], dqn: ())";
        assert!(ConvDqnConfig::from_ron_str(bad, "bad.ron").is_err());
    }
}
