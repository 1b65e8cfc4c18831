//! One DQN gradient step, fused: the TD target, the Huber loss and its gradient, back-propagation, the
//! global-norm clip and the Adam update, all into buffers allocated once. Checked against candle's
//! straightforward version ([`crate::CandleReference`]) in the tests.

use crate::architecture::Architecture;
use crate::config::{DqnConfig, TargetUpdate};
use crate::error::Error;
use crate::network::{Activations, Kernel, argmax, backward, forward};
use crate::replay::Batch;

/// Adam (see `Learner::adam_step`) takes a gradient smaller in magnitude as zero in its first moment.
const GRAD_FLOOR: f32 = 1e-30;

/// ... and in its second moment below this, where the square would be subnormal (`sqrt` of the
/// smallest normal f32).
const SQUARE_FLOOR: f32 = 1.1e-19;

/// PyTorch's `clip_grad_norm_` adds this to the norm before dividing.
const CLIP_EPS: f64 = 1e-6;

/// The learning state: online and target parameters, Adam moments, and reusable buffers.
#[derive(Debug, Clone)]
pub(crate) struct Learner {
    pub arch: Architecture,
    pub online: Vec<f32>,
    pub target: Vec<f32>,
    grads: Vec<f32>,
    adam_m: Vec<f32>,
    adam_v: Vec<f32>,
    adam_t: i32,
    online_acts: Activations,
    next_acts: Activations,
    next_online_acts: Activations,
    targets: Vec<f32>,
    /// The mean of `|TD target|` over the last update's batch (0 before any update).
    pub last_td_target: f32,
    grad_output: Vec<f32>,
    settings: Settings,
    kernel: Kernel,
}

#[derive(Debug, Clone, Copy)]
struct Settings {
    gamma: f32,
    huber_delta: f32,
    max_grad_norm: Option<f64>,
    double_dqn: bool,
    lr: f32,
    beta1: f32,
    beta2: f32,
    eps: f32,
}

impl Learner {
    pub fn new(arch: Architecture, online: Vec<f32>, config: &DqnConfig) -> Self {
        let n = arch.num_params();
        let batch = config.batch_size;
        let kernel = Kernel::best(&arch);
        Self {
            kernel,
            target: online.clone(),
            online,
            grads: vec![0.0; n],
            adam_m: vec![0.0; n],
            adam_v: vec![0.0; n],
            adam_t: 0,
            online_acts: Activations::with_kernel(&arch, batch, kernel),
            next_acts: Activations::with_kernel(&arch, batch, kernel),
            next_online_acts: Activations::with_kernel(
                &arch,
                if config.double_dqn { batch } else { 0 },
                kernel,
            ),
            targets: vec![0.0; batch],
            last_td_target: 0.0,
            grad_output: vec![0.0; batch * arch.output_len()],
            settings: Settings {
                gamma: config.gamma as f32,
                huber_delta: config.huber_delta as f32,
                max_grad_norm: config.max_grad_norm,
                double_dqn: config.double_dqn,
                lr: config.learning_rate as f32,
                beta1: config.adam_beta1 as f32,
                beta2: config.adam_beta2 as f32,
                eps: config.adam_eps as f32,
            },
            arch,
        }
    }

    /// One gradient step on `batch`; returns the loss before the step.
    pub fn update(&mut self, batch: &Batch) -> Result<f32, Error> {
        let b = batch.len();
        let n_obs = self.arch.input_len();
        let n_act = self.arch.output_len();
        if b == 0 {
            return Err(Error::shape("batch transitions (at least one)", 1, 0));
        }
        for (what, expected, len) in [
            ("batch observations", b * n_obs, batch.observations.len()),
            (
                "batch next observations",
                b * n_obs,
                batch.next_observations.len(),
            ),
            ("batch rewards", b, batch.rewards.len()),
            ("batch terminated flags", b, batch.terminated.len()),
        ] {
            if len != expected {
                return Err(Error::shape(what, expected, len));
            }
        }
        if let Some(&a) = batch.actions.iter().find(|&&a| a as usize >= n_act) {
            return Err(Error::shape(
                "batch action (number of actions)",
                n_act,
                a as usize + 1,
            ));
        }
        for acts in [&mut self.online_acts, &mut self.next_acts] {
            resize(acts, &self.arch, b, self.kernel);
        }
        if self.settings.double_dqn {
            resize(&mut self.next_online_acts, &self.arch, b, self.kernel);
        }
        self.targets.resize(b, 0.0);
        self.grad_output.resize(b * n_act, 0.0);

        // TD targets from the target network (and the online one for double DQN).
        self.next_acts
            .input_mut()
            .copy_from_slice(&batch.next_observations);
        forward(&self.arch, &self.target, &mut self.next_acts)?;
        let online_next = if self.settings.double_dqn {
            self.next_online_acts
                .input_mut()
                .copy_from_slice(&batch.next_observations);
            forward(&self.arch, &self.online, &mut self.next_online_acts)?;
            Some(self.next_online_acts.output())
        } else {
            None
        };
        td_targets(
            &batch.rewards,
            &batch.terminated,
            self.next_acts.output(),
            online_next,
            n_act,
            self.settings.gamma,
            &mut self.targets,
        );
        self.last_td_target =
            (self.targets.iter().map(|y| f64::from(y.abs())).sum::<f64>() / b as f64) as f32;

        // Q(s, a), the loss and its gradient with respect to the network's outputs.
        self.online_acts.input_mut().copy_from_slice(&batch.observations);
        forward(&self.arch, &self.online, &mut self.online_acts)?;
        let q = self.online_acts.output();
        self.grad_output.fill(0.0);
        let mut loss = 0.0f64;
        let inv_b = 1.0 / b.max(1) as f32;
        for k in 0..b {
            let a = batch.actions[k] as usize;
            let (l, g) = huber(q[k * n_act + a] - self.targets[k], self.settings.huber_delta);
            loss += l as f64;
            self.grad_output[k * n_act + a] = g * inv_b;
        }
        let loss = (loss / b.max(1) as f64) as f32;

        backward(
            &self.arch,
            &self.online,
            &mut self.online_acts,
            &self.grad_output,
            &mut self.grads,
        )?;
        if let Some(max_norm) = self.settings.max_grad_norm {
            clip_grad_norm(&mut self.grads, max_norm);
        }
        self.adam_step();
        Ok(loss)
    }

    /// Adam (candle's `AdamW` with zero weight decay, PyTorch's `Adam`) as one loop over all parameters.
    fn adam_step(&mut self) {
        self.adam_t += 1;
        let s = self.settings;
        let scale_m = (1.0 / (1.0 - (s.beta1 as f64).powi(self.adam_t))) as f32;
        let scale_v = (1.0 / (1.0 - (s.beta2 as f64).powi(self.adam_t))) as f32;
        let (one_b1, one_b2) = (1.0 - s.beta1, 1.0 - s.beta2);
        let (online, adam_m, adam_v, grads) =
            (&mut self.online, &mut self.adam_m, &mut self.adam_v, &self.grads);
        // Compiled for the CPU's widest SIMD (AVX2/FMA here), chosen once at run time by pulp.
        pulp::Arch::new().dispatch(|| {
            for (((theta, m), v), &g) in online
                .iter_mut()
                .zip(adam_m.iter_mut())
                .zip(adam_v.iter_mut())
                .zip(grads)
            {
                // No subnormal numbers: an arithmetic instruction that reads or makes one takes a
                // microcode assist (about a hundred cycles) on x86, and real training makes them in
                // bulk (a dead ReLU unit's weights get exact zero gradients, so their first moment
                // decays by beta1 each step through the whole subnormal range). A gradient below
                // 1e-30 counts as zero (below 1.1e-19 in the second moment, whose square would be
                // subnormal), and a moment below the smallest normal f32 (1.2e-38) is stored as
                // zero; each moves a parameter by less than 1e-22 times the learning rate, far
                // below f32's resolution of any parameter here. Branch-free selects, so the loop
                // still vectorises.
                let g_m = if g.abs() < GRAD_FLOOR { 0.0 } else { g };
                let g_sq = if g.abs() < SQUARE_FLOOR { 0.0 } else { g * g };
                let m_new = s.beta1 * *m + one_b1 * g_m;
                let v_new = s.beta2 * *v + one_b2 * g_sq;
                *m = if m_new.abs() < f32::MIN_POSITIVE {
                    0.0
                } else {
                    m_new
                };
                *v = if v_new < f32::MIN_POSITIVE { 0.0 } else { v_new };
                let m_hat = *m * scale_m;
                let v_hat = *v * scale_v;
                *theta -= s.lr * (m_hat / (v_hat.sqrt() + s.eps));
            }
        });
    }

    /// Moves the target network towards the online one.
    pub fn update_target(&mut self, rule: TargetUpdate) {
        match rule {
            TargetUpdate::Hard { .. } => self.target.copy_from_slice(&self.online),
            TargetUpdate::Polyak { tau, .. } => {
                let tau = tau as f32;
                for (t, &o) in self.target.iter_mut().zip(&self.online) {
                    *t = tau * o + (1.0 - tau) * *t;
                }
            }
        }
    }

    /// The kernel of the training step's dense layers.
    pub fn kernel(&self) -> Kernel {
        self.kernel
    }

    /// Runs the training step's dense layers with `kernel` from now on (buffers rebuilt at the next
    /// step); `false`, and nothing changes, when `kernel` cannot run this network on this CPU.
    pub fn set_kernel(&mut self, kernel: Kernel) -> bool {
        if !kernel.supports(&self.arch) {
            return false;
        }
        self.kernel = kernel;
        true
    }

    /// Batched forward pass of the online network over the rows in `acts` (batched acting).
    pub fn online_q_batch(&self, acts: &mut Activations) -> Result<(), Error> {
        forward(&self.arch, &self.online, acts)
    }

    /// The mean over the rows of `probe` (whole observations, `acts.batch` of them) of `max_a Q(s, a)`,
    /// for the online and the target network, each by one batched forward pass through `acts`.
    pub fn mean_max_q(&self, probe: &[f32], acts: &mut Activations) -> Result<(f64, f64), Error> {
        let n_act = self.arch.output_len();
        let mut means = [0.0f64; 2];
        for (mean, params) in means.iter_mut().zip([&self.online, &self.target]) {
            acts.input_mut().copy_from_slice(probe);
            forward(&self.arch, params, acts)?;
            let rows = acts.output().chunks_exact(n_act);
            let count = rows.len().max(1) as f64;
            *mean = rows
                .map(|q| f64::from(q.iter().copied().fold(f32::NEG_INFINITY, f32::max)))
                .sum::<f64>()
                / count;
        }
        Ok((means[0], means[1]))
    }
}

fn resize(acts: &mut Activations, arch: &Architecture, batch: usize, kernel: Kernel) {
    if acts.batch != batch || acts.kernel() != kernel {
        *acts = Activations::with_kernel(arch, batch, kernel);
    }
}

/// The Huber loss of one TD error `diff` and its derivative:
/// `0.5 diff^2` and `diff` when `|diff| <= delta`, else `delta (|diff| - 0.5 delta)` and
/// `delta sign(diff)` (with `delta = 1` this is PyTorch's `smooth_l1_loss`).
pub(crate) fn huber(diff: f32, delta: f32) -> (f32, f32) {
    if diff.abs() <= delta {
        (0.5 * diff * diff, diff)
    } else {
        (delta * (diff.abs() - 0.5 * delta), delta * diff.signum())
    }
}

/// TD targets `r + gamma (1 - terminated) Q_target(s', a*)`, with `a* = argmax_a Q_target(s', a)`, or
/// `argmax_a Q_online(s', a)` when `next_q_online` is given (double DQN). Truncation is not an input:
/// a truncated transition bootstraps like any other.
pub(crate) fn td_targets(
    rewards: &[f32],
    terminated: &[bool],
    next_q_target: &[f32],
    next_q_online: Option<&[f32]>,
    num_actions: usize,
    gamma: f32,
    out: &mut [f32],
) {
    for (k, ((y, &r), &done)) in out.iter_mut().zip(rewards).zip(terminated).enumerate() {
        let row = &next_q_target[k * num_actions..(k + 1) * num_actions];
        let next_value = match next_q_online {
            Some(online) => row[argmax(&online[k * num_actions..(k + 1) * num_actions])],
            None => row.iter().copied().fold(f32::NEG_INFINITY, f32::max),
        };
        *y = if done { r } else { r + gamma * next_value };
    }
}

/// Scales `grads` so that their global L2 norm is at most `max_norm` (PyTorch's `clip_grad_norm_`:
/// factor `max_norm / (norm + 1e-6)` when below 1); returns the norm before clipping.
pub(crate) fn clip_grad_norm(grads: &mut [f32], max_norm: f64) -> f64 {
    // Eight f32 partial sums (vectorised), combined in f64.
    let mut lanes = [0.0f32; 8];
    let chunks = grads.chunks_exact(8);
    let tail: f64 = chunks.remainder().iter().map(|&g| (g as f64) * (g as f64)).sum();
    for chunk in chunks {
        for (lane, &g) in lanes.iter_mut().zip(chunk) {
            *lane += g * g;
        }
    }
    let norm = (lanes.iter().map(|&l| l as f64).sum::<f64>() + tail).sqrt();
    let coef = max_norm / (norm + CLIP_EPS);
    if coef < 1.0 {
        let coef = coef as f32;
        for g in grads.iter_mut() {
            *g *= coef;
        }
    }
    norm
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Adam's moments are zero or normal at every step, even while a parameter's gradient stays at
    /// zero for long enough that its first moment (times 0.9 a step) would pass through the whole
    /// subnormal range (steps ~795 to ~948 here), and a gradient whose square is subnormal adds
    /// nothing to the second moment.
    #[test]
    fn adam_moments_never_become_subnormal() {
        let arch = Architecture::new(1, &[], 1);
        let mut learner = Learner::new(arch, vec![0.5, 0.1], &DqnConfig::default());
        learner.grads.copy_from_slice(&[1e-3, 1e-25]);
        learner.adam_step();
        assert_eq!(learner.adam_m[1], (1.0 - 0.9) * 1e-25);
        assert_eq!(learner.adam_v[1], 0.0);
        learner.grads.fill(0.0);
        for step in 0..1000 {
            learner.adam_step();
            for &x in learner.adam_m.iter().chain(&learner.adam_v) {
                assert!(x == 0.0 || x.is_normal(), "step {step}: moment {x:e}");
            }
        }
        // The first moment has reached zero, the second (times 0.999 a step) is still normal.
        assert_eq!(learner.adam_m[0], 0.0);
        assert!(learner.adam_v[0] > 1e-10);
        assert!(learner.online.iter().all(|p| p.is_finite()));
    }
}
