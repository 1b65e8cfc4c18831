//! An LSTM over the frames of one observation (seed 001's optional "LSTM of 256"): each of the
//! stacked frames goes through the convolutions on its own, and the LSTM reads their features oldest
//! first; its last hidden state feeds the dense layers. The memory is the frame stack, so replay
//! stays transition by transition (no sequences, no stored hidden state).
//!
//! PyTorch's `nn.LSTM` cell, gates in its order `i, f, g, o`:
//! `z = W_ih x_t + b_ih + W_hh h_{t-1} + b_hh`, `c_t = f * c_{t-1} + i * g`, `h_t = o * tanh(c_t)`, with
//! `h_0 = c_0 = 0`. Forward and backward (through time) are batched products on the single-threaded
//! kernel plus elementwise loops, into buffers allocated once.

use crate::error::Error;
use crate::kernels::{MatRef, matmul};

/// The shapes of the LSTM: `frames` steps of `input` features, `hidden` units.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct LstmGeometry {
    pub frames: usize,
    pub input: usize,
    pub hidden: usize,
}

impl LstmGeometry {
    fn gates(&self) -> usize {
        4 * self.hidden
    }

    /// Parameters: `W_ih (4H x input)`, `b_ih (4H)`, `W_hh (4H x H)`, `b_hh (4H)`, in that order (each
    /// weight followed by its bias, as the dense layers).
    pub fn param_len(&self) -> usize {
        let g = self.gates();
        g * self.input + g * self.hidden + 2 * g
    }

    /// Where `W_ih`, `W_hh`, `b_ih`, `b_hh` (in that order) lie inside the LSTM's parameter slice.
    pub fn offsets(&self) -> [std::ops::Range<usize>; 4] {
        let g = self.gates();
        let w_ih = 0..g * self.input;
        let b_ih = w_ih.end..w_ih.end + g;
        let w_hh = b_ih.end..b_ih.end + g * self.hidden;
        let b_hh = w_hh.end..w_hh.end + g;
        [w_ih, w_hh, b_ih, b_hh]
    }

    /// Rows `x_t` of every sample in `x` (`batch x frames x input`, sample-major): a strided view.
    fn step_rows<'a>(&self, x: &'a [f32], t: usize, batch: usize) -> MatRef<'a> {
        MatRef {
            data: &x[t * self.input..],
            rows: batch,
            cols: self.input,
            row_stride: self.frames * self.input,
            col_stride: 1,
        }
    }
}

/// What the forward pass keeps for the backward pass, per step, and the backward pass's scratch.
#[derive(Debug, Clone, Default)]
pub(crate) struct LstmActs {
    /// `frames x batch x 4H`: the gates after their nonlinearity.
    gates: Vec<f32>,
    /// `frames x batch x H`: the cell states.
    cells: Vec<f32>,
    /// `frames x batch x H`: `tanh` of the cell states.
    tanh_cells: Vec<f32>,
    /// `frames x batch x H`: the hidden states.
    hidden: Vec<f32>,
    grad_z: Vec<f32>,
    grad_h: Vec<f32>,
    grad_c: Vec<f32>,
    grad_x: Vec<f32>,
}

impl LstmActs {
    pub fn new(g: &LstmGeometry, batch: usize) -> Self {
        let (t, h) = (g.frames, g.hidden);
        Self {
            gates: vec![0.0; t * batch * 4 * h],
            cells: vec![0.0; t * batch * h],
            tanh_cells: vec![0.0; t * batch * h],
            hidden: vec![0.0; t * batch * h],
            grad_z: vec![0.0; batch * 4 * h],
            grad_h: vec![0.0; batch * h],
            grad_c: vec![0.0; batch * h],
            grad_x: vec![0.0; batch * g.input],
        }
    }
}

fn sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + (-x).exp())
}

/// Runs the LSTM over `x` (`batch x frames x input`) with `params` (the LSTM's slice) and writes the
/// last hidden state into `out` (`batch x hidden`).
pub(crate) fn forward(
    g: &LstmGeometry,
    params: &[f32],
    x: &[f32],
    batch: usize,
    acts: &mut LstmActs,
    out: &mut [f32],
) -> Result<(), Error> {
    let (h, n_gates) = (g.hidden, g.gates());
    let [w_ih, w_hh, b_ih, b_hh] = g.offsets().map(|r| &params[r]);
    for t in 0..g.frames {
        let z = &mut acts.gates[t * batch * n_gates..(t + 1) * batch * n_gates];
        for row in z.chunks_exact_mut(n_gates) {
            for ((v, &a), &b) in row.iter_mut().zip(b_ih).zip(b_hh) {
                *v = a + b;
            }
        }
        matmul(
            z,
            g.step_rows(x, t, batch),
            MatRef::transposed(w_ih, n_gates, g.input),
            true,
        )?;
        if t > 0 {
            let prev = &acts.hidden[(t - 1) * batch * h..t * batch * h];
            matmul(
                z,
                MatRef::row_major(prev, batch, h),
                MatRef::transposed(w_hh, n_gates, h),
                true,
            )?;
        }
        for k in 0..batch {
            let zk = &mut z[k * n_gates..(k + 1) * n_gates];
            let at = (t * batch + k) * h;
            for j in 0..h {
                let i = sigmoid(zk[j]);
                let f = sigmoid(zk[h + j]);
                let gg = zk[2 * h + j].tanh();
                let o = sigmoid(zk[3 * h + j]);
                zk[j] = i;
                zk[h + j] = f;
                zk[2 * h + j] = gg;
                zk[3 * h + j] = o;
                let c_prev = if t > 0 {
                    acts.cells[at - batch * h + j]
                } else {
                    0.0
                };
                let c = f * c_prev + i * gg;
                let tc = c.tanh();
                acts.cells[at + j] = c;
                acts.tanh_cells[at + j] = tc;
                acts.hidden[at + j] = o * tc;
            }
        }
    }
    let last = (g.frames - 1) * batch * h;
    out[..batch * h].copy_from_slice(&acts.hidden[last..last + batch * h]);
    Ok(())
}

/// Back-propagates `grad_out` (the loss's gradient with respect to the last hidden state, `batch x
/// hidden`, the batch of the last [`forward`]) through time: writes the LSTM's parameter gradient into
/// `grads` (its slice) and, when `grad_x` is given, the gradient with respect to the inputs (`batch x
/// frames x input`).
pub(crate) fn backward(
    g: &LstmGeometry,
    params: &[f32],
    x: &[f32],
    acts: &mut LstmActs,
    grad_out: &[f32],
    grads: &mut [f32],
    mut grad_x: Option<&mut [f32]>,
) -> Result<(), Error> {
    let (h, n_gates, n_in) = (g.hidden, g.gates(), g.input);
    let batch = grad_out.len() / h;
    if acts.grad_h.len() != batch * h {
        return Err(Error::shape(
            "LSTM output gradient",
            acts.grad_h.len(),
            grad_out.len(),
        ));
    }
    let [r_ih, r_hh, r_bih, r_bhh] = g.offsets();
    grads.fill(0.0);
    acts.grad_h.copy_from_slice(&grad_out[..batch * h]);
    acts.grad_c.fill(0.0);
    for t in (0..g.frames).rev() {
        for k in 0..batch {
            let gates = &acts.gates[(t * batch + k) * n_gates..(t * batch + k + 1) * n_gates];
            let dz = &mut acts.grad_z[k * n_gates..(k + 1) * n_gates];
            let at = (t * batch + k) * h;
            for j in 0..h {
                let (i, f, gg, o) = (gates[j], gates[h + j], gates[2 * h + j], gates[3 * h + j]);
                let tc = acts.tanh_cells[at + j];
                let c_prev = if t > 0 {
                    acts.cells[at - batch * h + j]
                } else {
                    0.0
                };
                let dh = acts.grad_h[k * h + j];
                let dc = acts.grad_c[k * h + j] + dh * o * (1.0 - tc * tc);
                dz[j] = dc * gg * i * (1.0 - i);
                dz[h + j] = dc * c_prev * f * (1.0 - f);
                dz[2 * h + j] = dc * i * (1.0 - gg * gg);
                dz[3 * h + j] = dh * tc * o * (1.0 - o);
                acts.grad_c[k * h + j] = dc * f;
            }
        }
        let dz = &acts.grad_z[..batch * n_gates];
        // dW_ih (4H x in) += dZ^T (4H x batch) * X_t (batch x in).
        matmul(
            &mut grads[r_ih.clone()],
            MatRef::transposed(dz, batch, n_gates),
            g.step_rows(x, t, batch),
            true,
        )?;
        for row in dz.chunks_exact(n_gates) {
            for (slot, &d) in grads[r_bih.clone()].iter_mut().zip(row) {
                *slot += d;
            }
        }
        if t > 0 {
            let prev = &acts.hidden[(t - 1) * batch * h..t * batch * h];
            matmul(
                &mut grads[r_hh.clone()],
                MatRef::transposed(dz, batch, n_gates),
                MatRef::row_major(prev, batch, h),
                true,
            )?;
            // dH_{t-1} (batch x H) = dZ (batch x 4H) * W_hh (4H x H).
            matmul(
                &mut acts.grad_h,
                MatRef::row_major(dz, batch, n_gates),
                MatRef::row_major(&params[r_hh.clone()], n_gates, h),
                false,
            )?;
        }
        if let Some(grad_x) = grad_x.as_deref_mut() {
            // dX_t (batch x in) = dZ (batch x 4H) * W_ih (4H x in), then into each sample's row t.
            matmul(
                &mut acts.grad_x,
                MatRef::row_major(dz, batch, n_gates),
                MatRef::row_major(&params[r_ih.clone()], n_gates, n_in),
                false,
            )?;
            for k in 0..batch {
                let at = (k * g.frames + t) * n_in;
                grad_x[at..at + n_in].copy_from_slice(&acts.grad_x[k * n_in..(k + 1) * n_in]);
            }
        }
    }
    // The two biases see the same gradient.
    let (head, tail) = grads.split_at_mut(r_bhh.start);
    tail[..n_gates].copy_from_slice(&head[r_bih]);
    Ok(())
}
