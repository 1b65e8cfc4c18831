//! The straightforward candle version of the same DQN update, kept as the reference the fused step is
//! tested against and as the baseline of `robobo-lab bench agent`: `candle_nn::Conv2d` (when the
//! network has convolutions) and `candle_nn::Linear` layers, the
//! target from a forward pass, `candle_nn::loss::huber`, `backward()`, a clip over the `GradStore`,
//! and `AdamW` with `weight_decay: 0.0` (`Optimizer::step`).
//!
//! candle's CPU matrix products use rayon's pool unless `RAYON_NUM_THREADS=1`; this reference is for
//! measurements and tests, never used inside a run.

use candle_core::{D, DType, Device, Module, Tensor, Var};
use candle_nn::{AdamW, Conv2d, Conv2dConfig, Linear, Optimizer, ParamsAdamW};

use crate::architecture::Architecture;
use crate::config::{DqnConfig, TargetUpdate};
use crate::dqn::Dqn;
use crate::error::Error;
use crate::replay::Batch;

/// The reference DQN learner on candle's tensor API.
pub struct CandleReference {
    arch: Architecture,
    online: Vec<(Var, Var)>,
    target: Vec<(Tensor, Tensor)>,
    optimizer: AdamW,
    config: DqnConfig,
    /// When set, Adam runs as one host loop per parameter instead of candle's tensor ops.
    host_adam: Option<HostAdam>,
}

/// Adam moments kept on the host for [`CandleReference::with_host_adam`].
struct HostAdam {
    t: i32,
    moments: Vec<(Vec<f32>, Vec<f32>)>,
}

impl std::fmt::Debug for CandleReference {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CandleReference")
            .field("sizes", &self.arch.sizes())
            .finish()
    }
}

impl CandleReference {
    /// A reference learner holding a copy of `agent`'s online and target weights and its config
    /// (Adam starts afresh).
    pub fn from_dqn(agent: &Dqn) -> Result<Self, Error> {
        let arch = agent.learner.arch.clone();
        let config = agent.config().clone();
        let mut online = Vec::new();
        let mut target = Vec::new();
        for (l, g) in arch.convs().iter().enumerate() {
            let shape = (g.out_channels, g.in_channels, g.kernel, g.kernel);
            let (w, b) = (arch.conv_weight_range(l), arch.conv_bias_range(l));
            let dev = &Device::Cpu;
            online.push((
                Var::from_slice(&agent.parameters()[w.clone()], shape, dev)?,
                Var::from_slice(&agent.parameters()[b.clone()], g.out_channels, dev)?,
            ));
            target.push((
                Tensor::from_slice(&agent.target_parameters()[w], shape, dev)?,
                Tensor::from_slice(&agent.target_parameters()[b], g.out_channels, dev)?,
            ));
        }
        if let Some(g) = arch.lstm() {
            // Two (weight, bias) pairs: input-to-hidden, hidden-to-hidden, as the flat layout.
            let start = arch.lstm_range().start;
            let [w_ih, w_hh, b_ih, b_hh] = g.offsets().map(|r| start + r.start..start + r.end);
            let dev = &Device::Cpu;
            for (w, b, cols) in [(w_ih, b_ih, g.input), (w_hh, b_hh, g.hidden)] {
                online.push((
                    Var::from_slice(&agent.parameters()[w.clone()], (4 * g.hidden, cols), dev)?,
                    Var::from_slice(&agent.parameters()[b.clone()], 4 * g.hidden, dev)?,
                ));
                target.push((
                    Tensor::from_slice(&agent.target_parameters()[w], (4 * g.hidden, cols), dev)?,
                    Tensor::from_slice(&agent.target_parameters()[b], 4 * g.hidden, dev)?,
                ));
            }
        }
        for l in 0..arch.num_layers() {
            let (n_in, n_out) = arch.layer_dims(l);
            let w = Var::from_slice(
                &agent.parameters()[arch.weight_range(l)],
                (n_out, n_in),
                &Device::Cpu,
            )?;
            let b = Var::from_slice(&agent.parameters()[arch.bias_range(l)], n_out, &Device::Cpu)?;
            online.push((w, b));
            let tw = Tensor::from_slice(
                &agent.target_parameters()[arch.weight_range(l)],
                (n_out, n_in),
                &Device::Cpu,
            )?;
            let tb = Tensor::from_slice(
                &agent.target_parameters()[arch.bias_range(l)],
                n_out,
                &Device::Cpu,
            )?;
            target.push((tw, tb));
        }
        let vars = online.iter().flat_map(|(w, b)| [w.clone(), b.clone()]).collect();
        let optimizer = AdamW::new(
            vars,
            ParamsAdamW {
                lr: config.learning_rate,
                beta1: config.adam_beta1,
                beta2: config.adam_beta2,
                eps: config.adam_eps,
                // candle's default is 0.01 (AdamW); the paper's optimiser is plain Adam.
                weight_decay: 0.0,
            },
        )?;
        Ok(Self {
            arch,
            online,
            target,
            optimizer,
            config,
            host_adam: None,
        })
    }

    /// The same learner with Adam fused into one host loop per parameter tensor (read the gradient,
    /// update the moments and the weight in one pass, write the weight back): candle's autograd with a
    /// fused optimiser step, the middle stage between the straightforward loop and the fused step.
    #[must_use]
    pub fn with_host_adam(mut self) -> Self {
        let moments = self
            .online
            .iter()
            .flat_map(|(w, b)| [w.elem_count(), b.elem_count()])
            .map(|n| (vec![0.0; n], vec![0.0; n]))
            .collect();
        self.host_adam = Some(HostAdam { t: 0, moments });
        self
    }

    fn host_adam_step(&mut self, grads: &candle_core::backprop::GradStore) -> Result<(), Error> {
        let Some(adam) = self.host_adam.as_mut() else {
            return Ok(());
        };
        adam.t += 1;
        let c = &self.config;
        let (b1, b2, lr, eps) = (
            c.adam_beta1 as f32,
            c.adam_beta2 as f32,
            c.learning_rate as f32,
            c.adam_eps as f32,
        );
        let scale_m = (1.0 / (1.0 - c.adam_beta1.powi(adam.t))) as f32;
        let scale_v = (1.0 / (1.0 - c.adam_beta2.powi(adam.t))) as f32;
        let vars = self.online.iter().flat_map(|(w, b)| [w, b]);
        for (var, (m, v)) in vars.zip(adam.moments.iter_mut()) {
            let Some(g) = grads.get(var.as_tensor()) else {
                continue;
            };
            let g = g.flatten_all()?.to_vec1::<f32>()?;
            let mut theta = var.as_tensor().flatten_all()?.to_vec1::<f32>()?;
            for (((p, m), v), g) in theta.iter_mut().zip(m.iter_mut()).zip(v.iter_mut()).zip(g) {
                *m = b1 * *m + (1.0 - b1) * g;
                *v = b2 * *v + (1.0 - b2) * (g * g);
                *p -= lr * ((*m * scale_m) / ((*v * scale_v).sqrt() + eps));
            }
            var.set(&Tensor::from_vec(theta, var.shape(), &Device::Cpu)?)?;
        }
        Ok(())
    }

    /// The network on `input` (`rows x observation`): convolutions + ReLU, flattened (with an LSTM:
    /// each frame alone, then the LSTM over the frames), then the MLP.
    fn network(&self, layers: &[(Tensor, Tensor)], input: &Tensor) -> Result<Tensor, Error> {
        let convs = self.arch.convs();
        let rows = input.dim(0)?;
        let lstm = self.arch.lstm();
        let mut x = match (self.arch.image(), lstm) {
            (Some((c, h, w)), Some(_)) => input.reshape((rows * c, 1, h, w))?,
            (Some((c, h, w)), None) => input.reshape((rows, c, h, w))?,
            (None, _) => input.clone(),
        };
        for (l, (w, b)) in layers[..convs.len()].iter().enumerate() {
            let config = Conv2dConfig {
                stride: convs[l].stride,
                ..Conv2dConfig::default()
            };
            x = Conv2d::new(w.clone(), Some(b.clone()), config)
                .forward(&x)?
                .relu()?;
        }
        let mut dense = &layers[convs.len()..];
        if let Some(g) = lstm {
            let x_seq = x.reshape((rows, g.frames, g.input))?;
            let ((w_ih, b_ih), (w_hh, b_hh)) = (&dense[0], &dense[1]);
            dense = &dense[2..];
            let sigmoid = |t: &Tensor| -> Result<Tensor, Error> { Ok((t.neg()?.exp()? + 1.0)?.recip()?) };
            let mut h = Tensor::zeros((rows, g.hidden), DType::F32, &Device::Cpu)?;
            let mut c = h.clone();
            for t in 0..g.frames {
                let x_t = x_seq.narrow(1, t, 1)?.squeeze(1)?;
                let z = x_t
                    .matmul(&w_ih.t()?)?
                    .broadcast_add(b_ih)?
                    .add(&h.matmul(&w_hh.t()?)?.broadcast_add(b_hh)?)?;
                let gates = z.chunk(4, 1)?;
                let (i, f) = (sigmoid(&gates[0])?, sigmoid(&gates[1])?);
                let (gg, o) = (gates[2].tanh()?, sigmoid(&gates[3])?);
                c = ((f * &c)? + (i * gg)?)?;
                h = (o * c.tanh()?)?;
            }
            x = h;
        } else if !convs.is_empty() {
            x = x.flatten_from(1)?;
        }
        for (l, (w, b)) in dense.iter().enumerate() {
            x = Linear::new(w.clone(), Some(b.clone())).forward(&x)?;
            if l + 1 < dense.len() {
                x = x.relu()?;
            }
        }
        Ok(x)
    }

    fn online_layers(&self) -> Vec<(Tensor, Tensor)> {
        self.online
            .iter()
            .map(|(w, b)| (w.as_tensor().clone(), b.as_tensor().clone()))
            .collect()
    }

    /// Online Q-values of `rows` observations (row-major), `rows x num_actions`.
    pub fn q_values(&self, observations: &[f32], rows: usize) -> Result<Vec<f32>, Error> {
        let x = Tensor::from_slice(observations, (rows, self.arch.input_len()), &Device::Cpu)?;
        Ok(self
            .network(&self.online_layers(), &x)?
            .flatten_all()?
            .to_vec1::<f32>()?)
    }

    /// The greedy action for one observation through candle (forward, argmax).
    pub fn act_greedy(&self, observation: &[f32]) -> Result<usize, Error> {
        let x = Tensor::from_slice(observation, (1, self.arch.input_len()), &Device::Cpu)?;
        let q = self.network(&self.online_layers(), &x)?;
        Ok(q.argmax(D::Minus1)?.flatten_all()?.to_vec1::<u32>()?[0] as usize)
    }

    /// One gradient step on `batch`, the straightforward way; returns the loss before the step.
    pub fn update(&mut self, batch: &Batch) -> Result<f32, Error> {
        let b = batch.len();
        let n = self.arch.input_len();
        let dev = &Device::Cpu;
        let obs = Tensor::from_slice(&batch.observations, (b, n), dev)?;
        let next_obs = Tensor::from_slice(&batch.next_observations, (b, n), dev)?;
        let actions = Tensor::from_slice(&batch.actions, (b, 1), dev)?;
        let rewards = Tensor::from_slice(&batch.rewards, b, dev)?;
        let not_done: Vec<f32> = batch
            .terminated
            .iter()
            .map(|&t| if t { 0.0 } else { 1.0 })
            .collect();
        let not_done = Tensor::from_slice(&not_done, b, dev)?;

        let next_q = self.network(&self.target, &next_obs)?;
        let next_value = if self.config.double_dqn {
            let online_next = self.network(&self.online_layers(), &next_obs)?.detach();
            let best = online_next.argmax_keepdim(1)?;
            next_q.gather(&best, 1)?.squeeze(1)?
        } else {
            next_q.max(1)?
        };
        let target = (rewards + (next_value * not_done)?.affine(self.config.gamma, 0.0)?)?.detach();
        let q = self
            .network(&self.online_layers(), &obs)?
            .gather(&actions, 1)?
            .squeeze(1)?;
        let loss = candle_nn::loss::huber(&q, &target, self.config.huber_delta)?;

        let mut grads = loss.backward()?;
        if let Some(max_norm) = self.config.max_grad_norm {
            let vars: Vec<&Var> = self.online.iter().flat_map(|(w, b)| [w, b]).collect();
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
        if self.host_adam.is_some() {
            self.host_adam_step(&grads)?;
        } else {
            self.optimizer.step(&grads)?;
        }
        Ok(loss.to_scalar::<f32>()?)
    }

    /// Moves the target network towards the online one by the configured rule.
    pub fn update_target(&mut self) -> Result<(), Error> {
        for ((w, b), (tw, tb)) in self.online.iter().zip(self.target.iter_mut()) {
            match self.config.target_update {
                TargetUpdate::Hard { .. } => {
                    *tw = w.as_tensor().copy()?;
                    *tb = b.as_tensor().copy()?;
                }
                TargetUpdate::Polyak { tau, .. } => {
                    *tw = ((w.as_tensor() * tau)? + (&*tw * (1.0 - tau))?)?;
                    *tb = ((b.as_tensor() * tau)? + (&*tb * (1.0 - tau))?)?;
                }
            }
        }
        Ok(())
    }

    /// The online parameters in [`Dqn::parameters`]' flat layout.
    pub fn parameters(&self) -> Result<Vec<f32>, Error> {
        let mut out = Vec::with_capacity(self.arch.num_params());
        for (w, b) in &self.online {
            out.extend(w.as_tensor().flatten_all()?.to_vec1::<f32>()?);
            out.extend(b.as_tensor().to_vec1::<f32>()?);
        }
        Ok(out)
    }
}
