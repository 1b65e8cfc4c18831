//! The DQN's settings, read from RON (`scenarios/agents/*.ron`).
//!
//! Defaults follow the source paper (seed 002) where it speaks: two hidden layers of 128 units, Smooth L1
//! loss, Adam, a replay buffer, a target network, 20 episodes of pure exploration. Where it is silent they
//! follow CleanRL's `dqn.py` (learning rate, buffer, batch, gamma, target period, learning starts, train
//! frequency, epsilon floor and decay length) and Stable-Baselines3 for the gradient-norm clip (10), which
//! CleanRL does not clip.

use serde::{Deserialize, Serialize};
use std::path::Path;

use crate::conv::ConvLayer;
use crate::error::{Error, ErrorKind};

/// Every setting of the DQN. Build one from RON with [`DqnConfig::from_ron_str`] or
/// [`DqnConfig::from_path`], or in code as `DqnConfig { learning_rate: 1e-3, ..Default::default() }`;
/// check it with [`DqnConfig::validate`] (the loaders and [`crate::Dqn::new`] do).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DqnConfig {
    /// Convolutions in front of the dense layers, for observations that are stacked images (seed 001's
    /// camera agent; the agent is then built with [`crate::Dqn::for_images`]). Default none: the
    /// observation goes straight into the dense layers.
    pub conv_layers: Vec<ConvLayer>,
    /// An LSTM of this many units over the observation's frames (seed 001's optional "LSTM of 256"):
    /// each frame goes through `conv_layers` on its own and the LSTM reads their features oldest
    /// first; its last hidden state feeds the dense layers. Needs image observations. Default `None`:
    /// the frames are the convolutions' input channels.
    pub lstm: Option<usize>,
    /// Units of each hidden dense layer (ReLU after each). Default `[128, 128]` (paper). May be empty
    /// after convolutions (their features then go straight to the Q-values).
    pub hidden_sizes: Vec<usize>,
    /// Adam step size. Default `2.5e-4` (CleanRL).
    pub learning_rate: f64,
    /// Adam's first-moment decay. Default `0.9` (PyTorch).
    pub adam_beta1: f64,
    /// Adam's second-moment decay. Default `0.999` (PyTorch).
    pub adam_beta2: f64,
    /// Adam's denominator epsilon. Default `1e-8` (PyTorch). There is no weight decay: the optimiser is
    /// candle's `AdamW` with `weight_decay: 0.0`, which is plain Adam.
    pub adam_eps: f64,
    /// Discount factor. Default `0.99` (CleanRL).
    pub gamma: f64,
    /// Transitions per gradient step. Default `128` (CleanRL).
    pub batch_size: usize,
    /// Replay buffer capacity in transitions; the oldest is overwritten when full. Default `10_000`
    /// (CleanRL).
    pub buffer_size: usize,
    /// Environment steps (over the whole run) before the first gradient step. Default `10_000` (CleanRL).
    pub learning_starts: u64,
    /// Gradient updates happen every this many environment steps. Default `10` (CleanRL).
    pub train_frequency: u64,
    /// Gradient steps per update. Default `1` (CleanRL).
    pub gradient_steps: usize,
    /// How the target network follows the online one. Default `Hard(every_steps: 500)` (CleanRL).
    pub target_update: TargetUpdate,
    /// Huber threshold of the Smooth L1 loss on the TD error. Default `1.0` (PyTorch `smooth_l1_loss`,
    /// paper).
    pub huber_delta: f64,
    /// Clip the global L2 norm of the gradient to this value (PyTorch `clip_grad_norm_`); `None` turns
    /// clipping off. Default `Some(10.0)` (Stable-Baselines3).
    pub max_grad_norm: Option<f64>,
    /// Double DQN: the online network picks the next action, the target network values it. Default
    /// `false` (CleanRL, paper).
    pub double_dqn: bool,
    /// Exploration schedule.
    pub epsilon: EpsilonSchedule,
    /// Counterfactual experience (CRM, Toro Icarte et al., JAIR 2022): every environment step stores,
    /// instead of the one transition, every experience the environment offers through
    /// [`crate::Environment::counterfactuals`] (for a task under a reward machine: the step seen from each
    /// phase, with that phase's one-hot, reward, next phase and end); the training schedule still counts
    /// environment steps. Training fails on an environment that offers none. Default `false`.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub counterfactual: bool,
}

/// How the target network is updated. Steps are environment steps of the whole run, counted only once
/// learning has started.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum TargetUpdate {
    /// Copy the online weights every `every_steps` environment steps.
    Hard {
        /// Period in environment steps.
        every_steps: u64,
    },
    /// `target = tau * online + (1 - tau) * target` every `every_steps` environment steps.
    Polyak {
        /// Mixing factor in (0, 1].
        tau: f64,
        /// Period in environment steps.
        every_steps: u64,
    },
}

/// Epsilon-greedy exploration: `exploration_episodes` episodes at `start` (pure exploration when
/// `start` is 1), then a decay to `end` counted in environment steps after those episodes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EpsilonSchedule {
    /// Episodes of exploration at `start` before the decay begins. Default `20` (paper).
    pub exploration_episodes: u64,
    /// Epsilon during exploration and at the start of the decay. Default `1.0` (CleanRL).
    pub start: f64,
    /// The floor. Default `0.05` (CleanRL).
    pub end: f64,
    /// The decay's shape. Default `Linear(steps: 250_000)`: CleanRL's exploration fraction 0.5 of its
    /// 500,000 steps.
    pub decay: Decay,
}

/// The shape of epsilon's decay from `start` to `end`; `t` counts environment steps since the
/// exploration episodes ended.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Decay {
    /// `max(end, start - (start - end) * t / steps)`: reaches the floor after `steps`.
    Linear {
        /// Steps from `start` to `end`.
        steps: u64,
    },
    /// `end + (start - end) * exp(-t / steps)`: `steps` is the time constant.
    Exponential {
        /// Time constant in steps.
        steps: u64,
    },
}

impl Default for DqnConfig {
    fn default() -> Self {
        Self {
            conv_layers: Vec::new(),
            lstm: None,
            hidden_sizes: vec![128, 128],
            learning_rate: 2.5e-4,
            adam_beta1: 0.9,
            adam_beta2: 0.999,
            adam_eps: 1e-8,
            gamma: 0.99,
            batch_size: 128,
            buffer_size: 10_000,
            learning_starts: 10_000,
            train_frequency: 10,
            gradient_steps: 1,
            target_update: TargetUpdate::Hard { every_steps: 500 },
            huber_delta: 1.0,
            max_grad_norm: Some(10.0),
            double_dqn: false,
            epsilon: EpsilonSchedule::default(),
            counterfactual: false,
        }
    }
}

impl Default for EpsilonSchedule {
    fn default() -> Self {
        Self {
            exploration_episodes: 20,
            start: 1.0,
            end: 0.05,
            decay: Decay::Linear { steps: 250_000 },
        }
    }
}

impl EpsilonSchedule {
    /// Epsilon for an episode that starts after `episodes_done` completed episodes, at `decay_steps`
    /// environment steps taken since the exploration episodes ended.
    pub fn value(&self, episodes_done: u64, decay_steps: u64) -> f64 {
        if episodes_done < self.exploration_episodes {
            return self.start;
        }
        let t = decay_steps as f64;
        match self.decay {
            Decay::Linear { steps } => {
                let fraction = (t / steps.max(1) as f64).min(1.0);
                self.start + (self.end - self.start) * fraction
            }
            Decay::Exponential { steps } => {
                self.end + (self.start - self.end) * (-t / steps.max(1) as f64).exp()
            }
        }
    }
}

/// The largest channel count, kernel side or stride a convolution may declare: far above any useful
/// network, and small enough that every size computed from them fits a `usize`.
pub const MAX_CONV_SIZE: usize = 4096;

impl DqnConfig {
    /// Parses a config from RON text; `origin` (a file name) is quoted in errors.
    pub fn from_ron_str(src: &str, origin: &str) -> Result<Self, Error> {
        let config: DqnConfig = ron::from_str(src).map_err(|e| {
            Error::from(ErrorKind::ConfigSyntax {
                origin: origin.to_string(),
                line: e.span.start.line,
                column: e.span.start.col,
                message: e.code.to_string(),
            })
        })?;
        config.validate().map_err(|e| e.at_value_in(origin, src))?;
        Ok(config)
    }

    /// Reads and parses a RON config file. A file that is not UTF-8 is an
    /// [`ErrorKind::ConfigSyntax`] at its first invalid byte.
    pub fn from_path(path: impl AsRef<Path>) -> Result<Self, Error> {
        let path = path.as_ref();
        let origin = path.display().to_string();
        let src = ron_locate::read_to_string(path).map_err(|e| match e {
            ron_locate::ReadError::Io(source) => Error::from(ErrorKind::Io {
                path: path.to_path_buf(),
                source,
            }),
            ron_locate::ReadError::NotUtf8(at) => Error::from(ErrorKind::ConfigSyntax {
                origin: origin.clone(),
                line: at.line,
                column: at.column,
                message: e.to_string(),
            }),
        })?;
        Self::from_ron_str(&src, &origin)
    }

    /// Checks that this config's network fits observations of stacked `(frames, height, width)` images
    /// (what [`crate::Dqn::for_images`] builds): every convolution's kernel fits its input. The error
    /// names the layer's field, e.g. `conv_layers[1].kernel` (place it in the file with
    /// [`Error::at_value_in`]).
    pub fn check_image(&self, image: (usize, usize, usize)) -> Result<(), Error> {
        crate::architecture::Architecture::for_images(
            image,
            &self.conv_layers,
            self.lstm,
            &self.hidden_sizes,
            1,
        )
        .map(|_| ())
    }

    /// The config as pretty RON (what a checkpoint stores).
    pub fn to_ron_string(&self) -> String {
        // Serialising plain structs of numbers, vectors and enums cannot fail; fall back to the debug
        // form rather than panic if it ever did.
        ron::ser::to_string_pretty(self, ron::ser::PrettyConfig::default())
            .unwrap_or_else(|e| format!("/* unserialisable config: {e} */ {self:?}"))
    }

    /// Checks every field's range; the error names the field.
    pub fn validate(&self) -> Result<(), Error> {
        let unit = |x: f64| (0.0..=1.0).contains(&x);
        if self.lstm == Some(0) {
            return Err(Error::invalid("lstm", "needs at least one unit, got 0"));
        }
        if (self.hidden_sizes.is_empty() && self.conv_layers.is_empty() && self.lstm.is_none())
            || self.hidden_sizes.contains(&0)
        {
            return Err(Error::invalid(
                "hidden_sizes",
                format!(
                    "needs at least one layer (or convolutions before it) and no empty layer, got {:?}",
                    self.hidden_sizes
                ),
            ));
        }
        for (i, layer) in self.conv_layers.iter().enumerate() {
            for (name, value) in [
                ("channels", layer.channels),
                ("kernel", layer.kernel),
                ("stride", layer.stride),
            ] {
                if value == 0 {
                    return Err(Error::invalid(
                        format!("conv_layers[{i}].{name}"),
                        "must be at least 1, got 0",
                    ));
                }
                if value > MAX_CONV_SIZE {
                    return Err(Error::invalid(
                        format!("conv_layers[{i}].{name}"),
                        format!("must be at most {MAX_CONV_SIZE}, got {value}"),
                    ));
                }
            }
        }
        if !(self.learning_rate.is_finite() && self.learning_rate > 0.0) {
            return Err(Error::invalid(
                "learning_rate",
                format!("must be positive, got {}", self.learning_rate),
            ));
        }
        if !(0.0..1.0).contains(&self.adam_beta1) {
            return Err(Error::invalid(
                "adam_beta1",
                format!("must be in [0, 1), got {}", self.adam_beta1),
            ));
        }
        if !(0.0..1.0).contains(&self.adam_beta2) {
            return Err(Error::invalid(
                "adam_beta2",
                format!("must be in [0, 1), got {}", self.adam_beta2),
            ));
        }
        if !(self.adam_eps.is_finite() && self.adam_eps > 0.0) {
            return Err(Error::invalid(
                "adam_eps",
                format!("must be positive, got {}", self.adam_eps),
            ));
        }
        if !unit(self.gamma) {
            return Err(Error::invalid(
                "gamma",
                format!("must be in [0, 1], got {}", self.gamma),
            ));
        }
        if self.batch_size == 0 {
            return Err(Error::invalid("batch_size", "must be at least 1"));
        }
        if self.buffer_size < self.batch_size {
            return Err(Error::invalid(
                "buffer_size",
                format!(
                    "must hold at least one batch ({}), got {}",
                    self.batch_size, self.buffer_size
                ),
            ));
        }
        if self.train_frequency == 0 {
            return Err(Error::invalid("train_frequency", "must be at least 1"));
        }
        if self.gradient_steps == 0 {
            return Err(Error::invalid("gradient_steps", "must be at least 1"));
        }
        match self.target_update {
            TargetUpdate::Hard { every_steps } | TargetUpdate::Polyak { every_steps, .. }
                if every_steps == 0 =>
            {
                return Err(Error::invalid("target_update.every_steps", "must be at least 1"));
            }
            TargetUpdate::Polyak { tau, .. } if !(tau > 0.0 && tau <= 1.0) => {
                return Err(Error::invalid(
                    "target_update.tau",
                    format!("must be in (0, 1], got {tau}"),
                ));
            }
            _ => {}
        }
        if !(self.huber_delta.is_finite() && self.huber_delta > 0.0) {
            return Err(Error::invalid(
                "huber_delta",
                format!("must be positive, got {}", self.huber_delta),
            ));
        }
        if let Some(norm) = self.max_grad_norm
            && !(norm.is_finite() && norm > 0.0)
        {
            return Err(Error::invalid(
                "max_grad_norm",
                format!("must be positive, got {norm}"),
            ));
        }
        let eps = &self.epsilon;
        if !unit(eps.start) {
            return Err(Error::invalid(
                "epsilon.start",
                format!("must be in [0, 1], got {}", eps.start),
            ));
        }
        if !unit(eps.end) {
            return Err(Error::invalid(
                "epsilon.end",
                format!("must be in [0, 1], got {}", eps.end),
            ));
        }
        let (Decay::Linear { steps } | Decay::Exponential { steps }) = eps.decay;
        if steps == 0 {
            return Err(Error::invalid("epsilon.decay.steps", "must be at least 1"));
        }
        Ok(())
    }
}
