//! The Q-network: optional convolutions (for stacked-frame observations, see [`crate::conv`]) then an
//! MLP `features -> hidden... -> n_actions` with ReLU, its parameters in one flat vector (each
//! convolution's `(out, in, k, k)` weight and bias, then `[W0, b0, W1, b1, ...]`, each `W` row-major
//! `(out, in)` like `candle_nn::Linear`), so the optimiser, the gradient clip and the target-network
//! update are single loops over one slice.

use crate::aligned::Aligned;
use crate::architecture::Architecture;
use crate::error::Error;
use crate::fused_mlp::{FusedActs, FusedCpu, Isa};
use crate::kernels::{MatRef, matmul};
use crate::lstm::{self, LstmActs};

/// Which implementation runs the dense layers of the training step and of batched acting.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum Kernel {
    /// candle's `gemm` kernel into reused buffers: any network (convolutions, LSTM), any CPU.
    Generic,
    /// The fused MLP kernel (`fused_mlp.rs`) on AVX-512F: plain MLPs. It rounds differently from
    /// [`Kernel::Generic`] (other summation order, fused multiply-adds), within 1e-5 on the tests'
    /// networks, and exactly as [`Kernel::FusedAvx2`].
    FusedAvx512,
    /// The same fused kernel on AVX2 with FMA, for CPUs without AVX-512: the same numbers, bit for bit,
    /// as [`Kernel::FusedAvx512`].
    FusedAvx2,
}

impl Kernel {
    /// The fastest kernel available for `arch` on this CPU.
    pub(crate) fn best(arch: &Architecture) -> Self {
        [Self::FusedAvx512, Self::FusedAvx2]
            .into_iter()
            .find(|kernel| kernel.supports(arch))
            .unwrap_or(Self::Generic)
    }

    /// Whether this kernel can run `arch` on this CPU.
    pub(crate) fn supports(self, arch: &Architecture) -> bool {
        match self.fused_isa() {
            None => true,
            Some(isa) => arch.image().is_none() && FusedCpu::with(isa).is_some(),
        }
    }

    /// The fused kernel on `isa`.
    pub(crate) fn fused(isa: Isa) -> Self {
        match isa {
            Isa::Avx512 => Self::FusedAvx512,
            Isa::Avx2 => Self::FusedAvx2,
        }
    }

    /// The instruction set of a fused kernel (`None` for [`Kernel::Generic`]).
    fn fused_isa(self) -> Option<Isa> {
        match self {
            Self::Generic => None,
            Self::FusedAvx512 => Some(Isa::Avx512),
            Self::FusedAvx2 => Some(Isa::Avx2),
        }
    }
}

/// Activations of one batched forward pass, kept for the backward pass. Buffers are reused.
#[derive(Debug, Clone, Default)]
pub(crate) struct Activations {
    /// The observations, when the network takes images (else they are `layers[0]`).
    images: Vec<f32>,
    /// Per convolution, the im2col matrices of the batch's images, one after the other.
    cols: Vec<Vec<f32>>,
    /// Per convolution, its outputs (after ReLU).
    conv_out: Vec<Vec<f32>>,
    /// The LSTM's states, when there is one.
    lstm: Option<LstmActs>,
    /// `layers[0]` is the dense part's input, `layers[l + 1]` the output of dense layer `l` (after ReLU
    /// for hidden layers).
    pub layers: Vec<Aligned>,
    /// Scratch for back-propagated gradients, two buffers swapped layer by layer.
    grad_a: Vec<f32>,
    grad_b: Vec<f32>,
    /// Scratch for one image's im2col gradient.
    grad_cols: Vec<f32>,
    /// The fused kernel's buffers, when it runs this network ([`Kernel::FusedAvx512`],
    /// [`Kernel::FusedAvx2`]).
    fused: Option<FusedActs>,
    pub batch: usize,
}

impl Activations {
    /// Buffers for `batch` rows, run by the fastest kernel for `arch` on this CPU.
    pub fn new(arch: &Architecture, batch: usize) -> Self {
        Self::with_kernel(arch, batch, Kernel::best(arch))
    }

    /// Buffers for `batch` rows run by `kernel` ([`Kernel::Generic`] where `kernel` cannot run `arch`).
    pub fn with_kernel(arch: &Architecture, batch: usize, kernel: Kernel) -> Self {
        let fused = kernel
            .fused_isa()
            .and_then(FusedCpu::with)
            .filter(|_| kernel.supports(arch) && batch > 0)
            .map(|cpu| FusedActs::new(cpu, arch.sizes(), batch));
        Self {
            fused,
            ..Self::generic(arch, batch)
        }
    }

    /// The kernel that runs these buffers.
    pub fn kernel(&self) -> Kernel {
        self.fused
            .as_ref()
            .map_or(Kernel::Generic, |fused| Kernel::fused(fused.isa()))
    }

    fn generic(arch: &Architecture, batch: usize) -> Self {
        let convs = arch.convs();
        let images = batch * arch.images_per_observation();
        let widest = arch
            .sizes()
            .iter()
            .map(|&n| n * batch)
            .chain(convs.iter().map(|g| g.output_len() * images))
            .chain(arch.lstm().map(|g| g.frames * g.input * batch))
            .max()
            .unwrap_or(0);
        Self {
            images: vec![
                0.0;
                if arch.image().is_some() {
                    arch.input_len() * batch
                } else {
                    0
                }
            ],
            cols: convs
                .iter()
                .map(|g| vec![0.0; g.patch_len() * g.positions() * images])
                .collect(),
            conv_out: convs.iter().map(|g| vec![0.0; g.output_len() * images]).collect(),
            lstm: arch.lstm().map(|g| LstmActs::new(g, batch)),
            layers: arch.sizes().iter().map(|&n| Aligned::zeros(n * batch)).collect(),
            grad_a: vec![0.0; widest],
            grad_b: vec![0.0; widest],
            grad_cols: vec![
                0.0;
                convs
                    .iter()
                    .skip(1)
                    .map(|g| g.patch_len() * g.positions())
                    .max()
                    .unwrap_or(0)
            ],
            fused: None,
            batch,
        }
    }

    /// The input rows (observations), to be filled before [`forward`].
    pub fn input_mut(&mut self) -> &mut [f32] {
        if self.images.is_empty() {
            &mut self.layers[0]
        } else {
            &mut self.images
        }
    }

    /// The network's outputs, `batch x num_actions`, after [`forward`].
    pub fn output(&self) -> &[f32] {
        self.layers.last().map(|l| &l[..]).unwrap_or(&[])
    }
}

/// Batched forward pass of the rows given through [`Activations::input_mut`]; fills every later layer.
pub(crate) fn forward(arch: &Architecture, params: &[f32], acts: &mut Activations) -> Result<(), Error> {
    if params.len() != arch.num_params() {
        return Err(Error::shape("parameters", arch.num_params(), params.len()));
    }
    let batch = acts.batch;
    if let Some(fused) = acts.fused.as_mut() {
        fused.forward(arch, params, &mut acts.layers, batch);
        return Ok(());
    }
    let images = batch * arch.images_per_observation();
    for (l, g) in arch.convs().iter().enumerate() {
        let (n_in, n_out, n_cols) = (g.input_len(), g.output_len(), g.patch_len() * g.positions());
        let weight = &params[arch.conv_weight_range(l)];
        let bias = &params[arch.conv_bias_range(l)];
        let (before, after) = acts.conv_out.split_at_mut(l);
        let input: &[f32] = if l == 0 { &acts.images } else { &before[l - 1] };
        let output = &mut after[0];
        let cols = &mut acts.cols[l];
        for k in 0..images {
            g.forward(
                weight,
                bias,
                &input[k * n_in..(k + 1) * n_in],
                &mut cols[k * n_cols..(k + 1) * n_cols],
                &mut output[k * n_out..(k + 1) * n_out],
            )?;
        }
    }
    let features: &[f32] = acts.conv_out.last().unwrap_or(&acts.images);
    match (arch.lstm(), acts.lstm.as_mut()) {
        (Some(g), Some(lstm_acts)) => lstm::forward(
            g,
            &params[arch.lstm_range()],
            features,
            batch,
            lstm_acts,
            &mut acts.layers[0],
        )?,
        _ if arch.image().is_some() => {
            let n = batch * arch.sizes()[0];
            acts.layers[0][..n].copy_from_slice(&features[..n]);
        }
        _ => {}
    }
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

/// Zeroes the gradient where the ReLU's output `h` was zero. A branch-free select, so the loop
/// vectorises (a branch per element costs about a third of the backward pass).
fn relu_backward(grad: &mut [f32], h: &[f32]) {
    for (g, &h) in grad.iter_mut().zip(h) {
        *g = if h > 0.0 { *g } else { 0.0 };
    }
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
    if let Some(fused) = acts.fused.as_mut() {
        fused.backward(arch, params, &mut acts.layers, batch, grad_output, grads);
        return Ok(());
    }
    let has_convs = !arch.convs().is_empty();
    let has_lstm = arch.lstm().is_some();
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
        if l > 0 || has_convs || has_lstm {
            // dH (batch x n_in) = dZ (batch x n_out) * W (n_out x n_in), then through the ReLU (the
            // features are the last convolution's ReLU output, unless they are the LSTM's state).
            let grad_h = &mut acts.grad_b[..batch * n_in];
            matmul(
                grad_h,
                MatRef::row_major(grad_z, batch, n_out),
                MatRef::row_major(&params[arch.weight_range(l)], n_out, n_in),
                false,
            )?;
            if l > 0 || !has_lstm {
                relu_backward(grad_h, input);
            }
            std::mem::swap(&mut acts.grad_a, &mut acts.grad_b);
        }
    }
    if let (Some(g), Some(lstm_acts)) = (arch.lstm(), acts.lstm.as_mut()) {
        let features: &[f32] = acts.conv_out.last().unwrap_or(&acts.images);
        let n_x = batch * g.frames * g.input;
        lstm::backward(
            g,
            &params[arch.lstm_range()],
            features,
            lstm_acts,
            &acts.grad_a[..batch * g.hidden],
            &mut grads[arch.lstm_range()],
            has_convs.then_some(&mut acts.grad_b[..n_x]),
        )?;
        if let Some(conv_features) = acts.conv_out.last() {
            relu_backward(&mut acts.grad_b[..n_x], conv_features);
            std::mem::swap(&mut acts.grad_a, &mut acts.grad_b);
        }
    }
    let images = batch * arch.images_per_observation();
    for (l, g) in arch.convs().iter().enumerate().rev() {
        let (n_in, n_out, n_cols) = (g.input_len(), g.output_len(), g.patch_len() * g.positions());
        let weight = &params[arch.conv_weight_range(l)];
        let (grad_weight, rest) = grads[arch.conv_weight_range(l).start..].split_at_mut(g.weight_len());
        let grad_bias = &mut rest[..g.out_channels];
        for k in 0..images {
            let grad_input = (l > 0).then(|| {
                (
                    &mut acts.grad_b[k * n_in..(k + 1) * n_in],
                    &mut acts.grad_cols[..n_cols],
                )
            });
            g.backward(
                weight,
                &acts.grad_a[k * n_out..(k + 1) * n_out],
                &acts.cols[l][k * n_cols..(k + 1) * n_cols],
                grad_weight,
                grad_bias,
                k > 0,
                grad_input,
            )?;
        }
        if l > 0 {
            relu_backward(&mut acts.grad_b[..images * n_in], &acts.conv_out[l - 1]);
            std::mem::swap(&mut acts.grad_a, &mut acts.grad_b);
        }
    }
    Ok(())
}

/// Forward pass of one observation from the flat weights, without kernel dispatch or allocation: the
/// acting path. SIMD through `pulp` (AVX2/FMA when the CPU has it, detected once at run time).
/// `scratch` must hold two buffers of the widest layer; returns the Q-values.
pub(crate) fn forward_one<'s>(
    arch: &Architecture,
    params: &[f32],
    observation: &[f32],
    scratch: &'s mut [Vec<f32>; 2],
) -> &'s [f32] {
    pulp::Arch::new().dispatch(ForwardOne {
        arch,
        params,
        observation,
        scratch: &mut *scratch,
    });
    &scratch[0][..arch.output_len()]
}

struct ForwardOne<'a> {
    arch: &'a Architecture,
    params: &'a [f32],
    observation: &'a [f32],
    scratch: &'a mut [Vec<f32>; 2],
}

impl pulp::WithSimd for ForwardOne<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, simd: S) {
        let [a, b] = self.scratch;
        let n0 = self.observation.len();
        a[..n0].copy_from_slice(self.observation);
        let last = self.arch.num_layers() - 1;
        for l in 0..self.arch.num_layers() {
            let (n_in, n_out) = self.arch.layer_dims(l);
            dense(
                simd,
                &self.params[self.arch.weight_range(l)],
                &self.params[self.arch.bias_range(l)],
                &a[..n_in],
                &mut b[..n_out],
                l < last,
            );
            std::mem::swap(a, b);
        }
    }
}

/// `out = W input + bias` (ReLU if `relu`), `W` row-major `(out.len(), input.len())`. Four rows at a
/// time with two accumulators each, so eight independent multiply-add chains hide the latency.
#[inline(always)]
fn dense<S: pulp::Simd>(simd: S, weights: &[f32], bias: &[f32], input: &[f32], out: &mut [f32], relu: bool) {
    let n_in = input.len();
    let (x_head, x_tail) = S::as_simd_f32s(input);
    let dot_tail = |row: &[f32]| -> f32 {
        row[n_in - x_tail.len()..]
            .iter()
            .zip(x_tail)
            .map(|(w, x)| w * x)
            .sum::<f32>()
    };
    let finish = |z: f32| if relu { z.max(0.0) } else { z };
    let zero = simd.splat_f32s(0.0);
    let mut out_quads = out.chunks_exact_mut(4);
    let mut bias_quads = bias.chunks_exact(4);
    let mut row_quads = weights.chunks_exact(4 * n_in);
    for ((o, b), rows) in (&mut out_quads).zip(&mut bias_quads).zip(&mut row_quads) {
        let (r0, rest) = rows.split_at(n_in);
        let (r1, rest) = rest.split_at(n_in);
        let (r2, r3) = rest.split_at(n_in);
        let (w0, w1, w2, w3) = (
            S::as_simd_f32s(r0).0,
            S::as_simd_f32s(r1).0,
            S::as_simd_f32s(r2).0,
            S::as_simd_f32s(r3).0,
        );
        let mut acc = [zero; 8];
        let pairs = x_head.len() / 2;
        for k in 0..pairs {
            let (xa, xb) = (x_head[2 * k], x_head[2 * k + 1]);
            acc[0] = simd.mul_add_f32s(w0[2 * k], xa, acc[0]);
            acc[1] = simd.mul_add_f32s(w0[2 * k + 1], xb, acc[1]);
            acc[2] = simd.mul_add_f32s(w1[2 * k], xa, acc[2]);
            acc[3] = simd.mul_add_f32s(w1[2 * k + 1], xb, acc[3]);
            acc[4] = simd.mul_add_f32s(w2[2 * k], xa, acc[4]);
            acc[5] = simd.mul_add_f32s(w2[2 * k + 1], xb, acc[5]);
            acc[6] = simd.mul_add_f32s(w3[2 * k], xa, acc[6]);
            acc[7] = simd.mul_add_f32s(w3[2 * k + 1], xb, acc[7]);
        }
        if x_head.len() % 2 == 1 {
            let k = x_head.len() - 1;
            let x = x_head[k];
            acc[0] = simd.mul_add_f32s(w0[k], x, acc[0]);
            acc[2] = simd.mul_add_f32s(w1[k], x, acc[2]);
            acc[4] = simd.mul_add_f32s(w2[k], x, acc[4]);
            acc[6] = simd.mul_add_f32s(w3[k], x, acc[6]);
        }
        for (r, row) in [r0, r1, r2, r3].into_iter().enumerate() {
            let sum = simd.reduce_sum_f32s(simd.add_f32s(acc[2 * r], acc[2 * r + 1]));
            o[r] = finish(b[r] + sum + dot_tail(row));
        }
    }
    // The last rows when the width is not a multiple of four.
    let rows = row_quads.remainder().chunks_exact(n_in);
    for ((o, &b), row) in out_quads
        .into_remainder()
        .iter_mut()
        .zip(bias_quads.remainder())
        .zip(rows)
    {
        let w = S::as_simd_f32s(row).0;
        let mut acc = zero;
        for (&w, &x) in w.iter().zip(x_head) {
            acc = simd.mul_add_f32s(w, x, acc);
        }
        *o = finish(b + simd.reduce_sum_f32s(acc) + dot_tail(row));
    }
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
