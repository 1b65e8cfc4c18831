//! The Q-network: an MLP `obs -> hidden... -> n_actions` with ReLU, its parameters in one flat vector
//! (`[W0, b0, W1, b1, ...]`, each `W` row-major `(out, in)` like `candle_nn::Linear`), so the optimiser,
//! the gradient clip and the target-network update are single loops over one slice.

use rand::Rng;
use rand_chacha::ChaCha8Rng;

use crate::error::Error;
use crate::kernels::{MatRef, matmul};

/// The shape of an MLP and where each layer's parameters live in the flat vector.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Architecture {
    /// Layer widths, input first, output last.
    sizes: Vec<usize>,
    /// Offset of each layer's weight matrix; its bias follows it.
    offsets: Vec<usize>,
    len: usize,
}

impl Architecture {
    pub fn new(observation_len: usize, hidden: &[usize], num_actions: usize) -> Self {
        let mut sizes = Vec::with_capacity(hidden.len() + 2);
        sizes.push(observation_len);
        sizes.extend_from_slice(hidden);
        sizes.push(num_actions);
        let mut offsets = Vec::with_capacity(sizes.len() - 1);
        let mut len = 0;
        for pair in sizes.windows(2) {
            offsets.push(len);
            len += pair[0] * pair[1] + pair[1];
        }
        Self { sizes, offsets, len }
    }

    /// Layer widths, input first.
    pub fn sizes(&self) -> &[usize] {
        &self.sizes
    }

    pub fn num_layers(&self) -> usize {
        self.offsets.len()
    }

    pub fn input_len(&self) -> usize {
        self.sizes[0]
    }

    pub fn output_len(&self) -> usize {
        self.sizes[self.sizes.len() - 1]
    }

    /// Total number of parameters.
    pub fn num_params(&self) -> usize {
        self.len
    }

    /// `(inputs, outputs)` of layer `l`.
    pub fn layer_dims(&self, l: usize) -> (usize, usize) {
        (self.sizes[l], self.sizes[l + 1])
    }

    /// Range of layer `l`'s weight matrix in the flat vector.
    pub fn weight_range(&self, l: usize) -> std::ops::Range<usize> {
        let (i, o) = self.layer_dims(l);
        self.offsets[l]..self.offsets[l] + i * o
    }

    /// Range of layer `l`'s bias in the flat vector.
    pub fn bias_range(&self, l: usize) -> std::ops::Range<usize> {
        let (i, o) = self.layer_dims(l);
        let start = self.offsets[l] + i * o;
        start..start + o
    }

    /// PyTorch's default `nn.Linear` initialisation: weights and biases uniform in
    /// `[-1/sqrt(fan_in), 1/sqrt(fan_in))`, drawn from `rng` layer by layer.
    pub fn init_params(&self, rng: &mut ChaCha8Rng) -> Vec<f32> {
        let mut params = vec![0.0f32; self.len];
        for l in 0..self.num_layers() {
            let (fan_in, _) = self.layer_dims(l);
            let bound = 1.0 / (fan_in.max(1) as f32).sqrt();
            for range in [self.weight_range(l), self.bias_range(l)] {
                for p in &mut params[range] {
                    *p = rng.random_range(-bound..bound);
                }
            }
        }
        params
    }
}

/// Activations of one batched forward pass, kept for the backward pass. Buffers are reused.
#[derive(Debug, Clone, Default)]
pub(crate) struct Activations {
    /// `layers[0]` is the input, `layers[l + 1]` the output of layer `l` (after ReLU for hidden layers).
    pub layers: Vec<Vec<f32>>,
    /// Scratch for back-propagated gradients, two buffers swapped layer by layer.
    grad_a: Vec<f32>,
    grad_b: Vec<f32>,
    pub batch: usize,
}

impl Activations {
    pub fn new(arch: &Architecture, batch: usize) -> Self {
        let widest = arch.sizes().iter().copied().max().unwrap_or(0);
        Self {
            layers: arch.sizes().iter().map(|&n| vec![0.0; n * batch]).collect(),
            grad_a: vec![0.0; widest * batch],
            grad_b: vec![0.0; widest * batch],
            batch,
        }
    }

    /// The input rows, to be filled before [`forward`].
    pub fn input_mut(&mut self) -> &mut [f32] {
        &mut self.layers[0]
    }

    /// The network's outputs, `batch x num_actions`, after [`forward`].
    pub fn output(&self) -> &[f32] {
        self.layers.last().map(Vec::as_slice).unwrap_or(&[])
    }
}

/// Batched forward pass of the rows in `acts.layers[0]`; fills every later layer.
pub(crate) fn forward(arch: &Architecture, params: &[f32], acts: &mut Activations) -> Result<(), Error> {
    if params.len() != arch.num_params() {
        return Err(Error::shape("parameters", arch.num_params(), params.len()));
    }
    let batch = acts.batch;
    let last = arch.num_layers() - 1;
    for l in 0..arch.num_layers() {
        let (n_in, n_out) = arch.layer_dims(l);
        let (before, after) = acts.layers.split_at_mut(l + 1);
        let input = &before[l];
        let out = &mut after[0][..batch * n_out];
        let bias = &params[arch.bias_range(l)];
        for row in out.chunks_exact_mut(n_out) {
            row.copy_from_slice(bias);
        }
        // out (batch x n_out) += input (batch x n_in) * W^T (n_in x n_out).
        matmul(
            out,
            MatRef::row_major(&input[..batch * n_in], batch, n_in),
            MatRef::transposed(&params[arch.weight_range(l)], n_out, n_in),
            true,
        )?;
        if l < last {
            for x in out.iter_mut() {
                *x = x.max(0.0);
            }
        }
    }
    Ok(())
}

/// Back-propagates `grad_output` (`batch x num_actions`, the loss's gradient with respect to the
/// outputs of the last [`forward`] on `acts`) and writes the parameter gradient into `grads`.
pub(crate) fn backward(
    arch: &Architecture,
    params: &[f32],
    acts: &mut Activations,
    grad_output: &[f32],
    grads: &mut [f32],
) -> Result<(), Error> {
    if grads.len() != arch.num_params() {
        return Err(Error::shape("gradient", arch.num_params(), grads.len()));
    }
    let batch = acts.batch;
    let n_last = arch.output_len();
    if grad_output.len() != batch * n_last {
        return Err(Error::shape("output gradient", batch * n_last, grad_output.len()));
    }
    acts.grad_a[..batch * n_last].copy_from_slice(grad_output);
    for l in (0..arch.num_layers()).rev() {
        let (n_in, n_out) = arch.layer_dims(l);
        let grad_z = &acts.grad_a[..batch * n_out];
        let input = &acts.layers[l][..batch * n_in];
        // dW (n_out x n_in) = dZ^T (n_out x batch) * input (batch x n_in).
        matmul(
            &mut grads[arch.weight_range(l)],
            MatRef::transposed(grad_z, batch, n_out),
            MatRef::row_major(input, batch, n_in),
            false,
        )?;
        let grad_bias = &mut grads[arch.bias_range(l)];
        grad_bias.fill(0.0);
        for row in grad_z.chunks_exact(n_out) {
            for (g, &d) in grad_bias.iter_mut().zip(row) {
                *g += d;
            }
        }
        if l > 0 {
            // dH (batch x n_in) = dZ (batch x n_out) * W (n_out x n_in), then through the ReLU.
            let grad_h = &mut acts.grad_b[..batch * n_in];
            matmul(
                grad_h,
                MatRef::row_major(grad_z, batch, n_out),
                MatRef::row_major(&params[arch.weight_range(l)], n_out, n_in),
                false,
            )?;
            for (g, &h) in grad_h.iter_mut().zip(input) {
                if h <= 0.0 {
                    *g = 0.0;
                }
            }
            std::mem::swap(&mut acts.grad_a, &mut acts.grad_b);
        }
    }
    Ok(())
}

/// Forward pass of one observation with plain loops (no kernel dispatch, no allocation): the acting
/// path. `scratch` must hold two buffers of the widest layer; returns the Q-values.
pub(crate) fn forward_one<'s>(
    arch: &Architecture,
    params: &[f32],
    observation: &[f32],
    scratch: &'s mut [Vec<f32>; 2],
) -> &'s [f32] {
    let [a, b] = scratch;
    a[..observation.len()].copy_from_slice(observation);
    let last = arch.num_layers() - 1;
    for l in 0..arch.num_layers() {
        let (n_in, n_out) = arch.layer_dims(l);
        let weights = &params[arch.weight_range(l)];
        let bias = &params[arch.bias_range(l)];
        let input = &a[..n_in];
        for ((out, row), &b0) in b[..n_out].iter_mut().zip(weights.chunks_exact(n_in)).zip(bias) {
            let z = b0 + dot(row, input);
            *out = if l < last { z.max(0.0) } else { z };
        }
        std::mem::swap(a, b);
    }
    &a[..arch.output_len()]
}

/// Dot product with eight independent partial sums, which the compiler turns into SIMD lanes.
#[inline]
fn dot(x: &[f32], y: &[f32]) -> f32 {
    let mut lanes = [0.0f32; 8];
    let xc = x.chunks_exact(8);
    let yc = y.chunks_exact(8);
    let (xr, yr) = (xc.remainder(), yc.remainder());
    for (xs, ys) in xc.zip(yc) {
        for i in 0..8 {
            lanes[i] += xs[i] * ys[i];
        }
    }
    let mut tail = 0.0;
    for (a, b) in xr.iter().zip(yr) {
        tail += a * b;
    }
    let pairs = [
        lanes[0] + lanes[4],
        lanes[1] + lanes[5],
        lanes[2] + lanes[6],
        lanes[3] + lanes[7],
    ];
    (pairs[0] + pairs[2]) + (pairs[1] + pairs[3]) + tail
}

/// Index of the largest value; the first one on ties (like `argmax` in PyTorch and candle on CPU).
pub(crate) fn argmax(values: &[f32]) -> usize {
    let mut best = 0;
    for (i, &v) in values.iter().enumerate().skip(1) {
        if v > values[best] {
            best = i;
        }
    }
    best
}
