//! The fused MLP kernel: the dense layers' forward and backward passes written for the DQN's shapes
//! (a batch of tens of rows, widths of a few to a few hundred) with AVX-512 or, where the CPU has no
//! AVX-512, AVX2 and FMA, chosen at run time.
//!
//! Why by hand: general GEMM kernels pack their operands and block for large matrices, and the `gemm`
//! crate on stable Rust runs its AVX2 kernels even on an AVX-512 CPU, so a 64 x 128 x 128 product
//! reached about a fifth of the core's FMA peak. Here the batch is the vector dimension: activations
//! are kept *feature-major* (`width x padded_batch`, the batch rounded up to 16 lanes, the padding
//! columns zero in every gradient), so that
//! - the forward pass `Z^T = W X^T + b` and the input gradient `dX^T = W^T dZ^T` broadcast one weight
//!   and multiply-add it into whole rows of the batch: a tile of a few output rows x 16 to 64 columns
//!   is held in registers as independent accumulators, with bias, ReLU and the ReLU's backward mask
//!   fused into its load and store;
//! - the weight gradient `dW = dZ^T X` takes the layer's input batch-major (the observations as
//!   given, hidden layers transposed once in the backward pass) and vectorises along the input width,
//!   masked loads and stores for widths that are not multiples of 16.
//!
//! The kernels are written once (`kernels!` in `x86`) over a 16-lane vector: one `zmm` register on
//! AVX-512, two `ymm` registers on AVX2, each with its own tile size. Every output value is the same
//! chain of fused multiply-adds in the same order on both, and the bias gradient's sum across lanes runs
//! the same tree, so the two round alike, bit for bit: a run's numbers are the same on an AVX-512 CPU
//! and an AVX2 one (the tests hold each against one scalar model of that order, bit for bit, and the two
//! against each other where the CPU has both). They differ from the generic path
//! ([`crate::kernels::matmul`]) only in rounding (sums in another order, fused multiply-adds); the tests
//! pin the two together to 1e-5.
//!
//! Unsafe code: the crate denies it; this module is the one documented exception besides the
//! `gemm` call. Every `unsafe` block is one of two kinds: (1) an unaligned (or masked) vector load or
//! store through a slice that the helper first cuts to the lanes touched, or that a tile bounds-checks
//! once for all its loads, so the slice's bounds check guarantees the memory, and (2) the call into a
//! `#[target_feature]` function from [`FusedCpu`]'s methods, whose only constructor checks the feature at
//! run time. It is measured (`robobo-lab bench agent`: the update with this kernel against the generic
//! one in the same run) and tested (`tests` below and the crate's candle comparisons, which run through
//! this kernel on a CPU with AVX2 or AVX-512).
#![expect(
    unsafe_code,
    reason = "AVX-512 and AVX2 loads/stores and target-feature calls; see the module documentation"
)]

use crate::aligned::Aligned;

/// Lanes of the kernels' vector of `f32`: one AVX-512 register, or two AVX2 registers.
pub(crate) const LANES: usize = 16;

/// The loop of [`fma_probe`] on one instruction set: independent chains of fused multiply-adds, one
/// register each, and the register's lanes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FmaProbeShape {
    /// Independent accumulators: enough to cover an FMA's latency on every FMA unit.
    pub chains: usize,
    /// `f32` lanes of one register.
    pub lanes: usize,
}

/// The shape of [`fma_probe`]'s loop on this CPU, or `None` where it does not run.
pub fn fma_probe_shape() -> Option<FmaProbeShape> {
    FusedCpu::detect().map(|cpu| cpu.isa().fma_probe_shape())
}

/// Runs `iterations` rounds of independent fused multiply-adds on the widest vectors of this CPU that
/// the fused kernel uses ([`fma_probe_shape`]; no memory traffic: the most FP32 work a core can do) and
/// returns the FLOPs done (`iterations x chains x lanes x 2`), or `None` on a CPU without AVX-512F or
/// AVX2 and FMA. The caller times it: the rate is this core's measured FP32 ceiling, which the fused
/// kernel can be held to (the FMA units per core and the clock under vector load cannot be read from
/// the CPU; `robobo-lab bench agent` prints it).
pub fn fma_probe(iterations: usize) -> Option<f64> {
    let cpu = FusedCpu::detect()?;
    std::hint::black_box(cpu.fma_chains(std::hint::black_box(iterations)));
    let shape = cpu.isa().fma_probe_shape();
    Some((iterations * shape.chains * shape.lanes * 2) as f64)
}

/// Runs the fused kernel's forward pass of one dense layer (`n_in` inputs, `n_out` outputs, ReLU, a batch
/// of `batch` columns) `iterations` times on fixed inputs that stay in cache, and returns the FLOPs done
/// (`iterations x 2 x n_in x n_out x batch`), or `None` where no fused kernel runs. The caller times it
/// against [`fma_probe`]: what the kernel reaches on data already in L1/L2, without the rest of an update.
pub fn dense_forward_probe(n_in: usize, n_out: usize, batch: usize, iterations: usize) -> Option<f64> {
    let cpu = FusedCpu::detect()?;
    let bp = padded(batch);
    let w: Vec<f32> = (0..n_in * n_out).map(|i| (i % 17) as f32 * 0.01 - 0.08).collect();
    let bias = vec![0.01; n_out];
    let mut x_t = Aligned::zeros(n_in * bp);
    for (i, v) in x_t.iter_mut().enumerate() {
        *v = (i % 13) as f32 * 0.01 - 0.06;
    }
    let mut out_t = Aligned::zeros(n_out * bp);
    for _ in 0..iterations {
        cpu.forward(&w, &bias, &x_t, &mut out_t, n_in, n_out, bp, true);
        std::hint::black_box(&mut out_t);
    }
    Some(2.0 * (n_in * n_out * batch * iterations) as f64)
}

/// The batch rounded up to whole vectors: the column count of the feature-major buffers.
pub(crate) fn padded(batch: usize) -> usize {
    batch.div_ceil(LANES) * LANES
}

/// The vector instructions a fused kernel runs on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Isa {
    /// AVX-512F: a vector is one 16-lane register.
    Avx512,
    /// AVX2 with FMA: a vector is two 8-lane registers.
    Avx2,
}

impl Isa {
    /// The FMA probe's loop on this instruction set: on AVX-512, 16 chains in 16 of the 32 registers (an
    /// FMA's latency of 4 cycles on Skylake-SP times up to 2 units, with room to spare); on AVX2, 12 of
    /// the 16 (a latency of 4 to 5 cycles times 2 units).
    pub const fn fma_probe_shape(self) -> FmaProbeShape {
        match self {
            Isa::Avx512 => FmaProbeShape {
                chains: 16,
                lanes: 16,
            },
            Isa::Avx2 => FmaProbeShape { chains: 12, lanes: 8 },
        }
    }
}

/// Proof that this CPU runs an [`Isa`]; the only way to reach the kernels. Built by
/// [`FusedCpu::detect`] or [`FusedCpu::with`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct FusedCpu(Isa);

/// Calls `$kernel($args)` of the module of `$cpu`'s instruction set.
macro_rules! dispatch {
    ($cpu:expr, $kernel:ident ($($arg:expr),*)) => {{
        #[cfg(target_arch = "x86_64")]
        // SAFETY: a `FusedCpu` exists only for an instruction set detected on this CPU.
        unsafe {
            match $cpu.0 {
                Isa::Avx512 => x86::avx512::$kernel($($arg),*),
                Isa::Avx2 => x86::avx2::$kernel($($arg),*),
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            let _ = ($($arg),*);
            unreachable!("no FusedCpu is built off x86_64")
        }
    }};
}

impl FusedCpu {
    /// The widest instruction set of this CPU that a fused kernel runs on: AVX-512F, else AVX2 with FMA.
    pub fn detect() -> Option<Self> {
        Self::with(Isa::Avx512).or_else(|| Self::with(Isa::Avx2))
    }

    /// `Some` when this CPU supports `isa` (checked once per call; std caches the CPUID result).
    pub fn with(isa: Isa) -> Option<Self> {
        #[cfg(target_arch = "x86_64")]
        {
            let supported = match isa {
                Isa::Avx512 => std::is_x86_feature_detected!("avx512f"),
                Isa::Avx2 => std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma"),
            };
            if supported {
                return Some(Self(isa));
            }
        }
        let _ = isa;
        None
    }

    /// The instruction set this proof is for.
    pub fn isa(self) -> Isa {
        self.0
    }

    /// `out_t = W x_t + bias` (ReLU when `relu`): `w` row-major `(n_out, n_in)`, `x_t` feature-major
    /// `(n_in, bp)`, `out_t` `(n_out, bp)`, `bp` a multiple of [`LANES`].
    #[allow(clippy::too_many_arguments, reason = "one dense layer's operands and shape")]
    pub fn forward(
        self,
        w: &[f32],
        bias: &[f32],
        x_t: &[f32],
        out_t: &mut [f32],
        n_in: usize,
        n_out: usize,
        bp: usize,
        relu: bool,
    ) {
        dispatch!(self, forward(w, bias, x_t, out_t, n_in, n_out, bp, relu))
    }

    /// `dx_t = W^T dz_t`, zeroed where `h_t` (the layer's input after its ReLU) is not positive when
    /// given: `w` `(n_out, n_in)`, `dz_t` `(n_out, bp)`, `dx_t` and `h_t` `(n_in, bp)`.
    #[allow(clippy::too_many_arguments, reason = "one dense layer's operands and shape")]
    pub fn input_gradient(
        self,
        w: &[f32],
        dz_t: &[f32],
        h_t: Option<&[f32]>,
        dx_t: &mut [f32],
        n_in: usize,
        n_out: usize,
        bp: usize,
    ) {
        dispatch!(self, input_gradient(w, dz_t, h_t, dx_t, n_in, n_out, bp))
    }

    /// `iterations` rounds of independent fused multiply-adds (`v = v * a + b`, in the loop of
    /// [`Isa::fma_probe_shape`]), the most FP32 work a core can do per cycle: enough chains to cover the
    /// instruction's latency on every FMA unit, no memory traffic. Returns the chains' sum (so that the
    /// work is not optimised away).
    pub fn fma_chains(self, iterations: usize) -> f32 {
        dispatch!(self, fma_chains(iterations))
    }

    /// [`to_feature_major`] through registers, a 16 x 16 block per transpose.
    pub fn to_feature_major(self, rows: &[f32], batch: usize, n: usize, bp: usize, t: &mut [f32]) {
        dispatch!(self, to_feature_major(rows, batch, n, bp, t))
    }

    /// [`to_batch_major`] through registers, a 16 x 16 block per transpose.
    pub fn to_batch_major(self, t: &[f32], batch: usize, n: usize, bp: usize, rows: &mut [f32]) {
        dispatch!(self, to_batch_major(t, batch, n, bp, rows))
    }

    /// `dw = dz_t x` (`(n_out, n_in)`, overwritten) and `db = dz_t 1` over the first `batch`
    /// columns: `dz_t` `(n_out, bp)` with zero padding columns, `x` batch-major `(batch, n_in)`.
    #[allow(clippy::too_many_arguments, reason = "one dense layer's operands and shape")]
    pub fn weight_gradient(
        self,
        dz_t: &[f32],
        x: &[f32],
        dw: &mut [f32],
        db: &mut [f32],
        n_in: usize,
        n_out: usize,
        batch: usize,
        bp: usize,
    ) {
        dispatch!(self, weight_gradient(dz_t, x, dw, db, n_in, n_out, batch, bp))
    }
}

/// Batch-major `rows` (`batch x n`) into feature-major `t` (`n x bp`), the padding columns zeroed: the
/// plain loop that [`FusedCpu::to_feature_major`] is tested against.
#[cfg(test)]
fn to_feature_major(rows: &[f32], batch: usize, n: usize, bp: usize, t: &mut [f32]) {
    for k0 in (0..n).step_by(LANES) {
        let k1 = (k0 + LANES).min(n);
        for b0 in (0..batch).step_by(LANES) {
            let b1 = (b0 + LANES).min(batch);
            for k in k0..k1 {
                let col = &mut t[k * bp + b0..k * bp + b1];
                for (i, x) in col.iter_mut().enumerate() {
                    *x = rows[(b0 + i) * n + k];
                }
            }
        }
        for k in k0..k1 {
            t[k * bp + batch..(k + 1) * bp].fill(0.0);
        }
    }
}

/// Feature-major `t` (`n x bp`) into batch-major `rows` (`batch x n`): the plain loop that
/// [`FusedCpu::to_batch_major`] is tested against.
#[cfg(test)]
fn to_batch_major(t: &[f32], batch: usize, n: usize, bp: usize, rows: &mut [f32]) {
    for b0 in (0..batch).step_by(LANES) {
        let b1 = (b0 + LANES).min(batch);
        for k0 in (0..n).step_by(LANES) {
            let k1 = (k0 + LANES).min(n);
            for b in b0..b1 {
                let row = &mut rows[b * n + k0..b * n + k1];
                for (i, x) in row.iter_mut().enumerate() {
                    *x = t[(k0 + i) * bp + b];
                }
            }
        }
    }
}

#[cfg(target_arch = "x86_64")]
mod x86 {
    /// Calls `$tile::<R, N>($args)` for the runtime `(r, n)`, `r` in `1..=6`, `n` in `1..=4`.
    macro_rules! tile {
        ($tile:ident, $r:expr, $n:expr, ($($arg:expr),*)) => {
            match ($r, $n) {
                (6, 4) => $tile::<6, 4>($($arg),*),
                (6, 3) => $tile::<6, 3>($($arg),*),
                (6, 2) => $tile::<6, 2>($($arg),*),
                (6, 1) => $tile::<6, 1>($($arg),*),
                (5, 4) => $tile::<5, 4>($($arg),*),
                (5, 3) => $tile::<5, 3>($($arg),*),
                (5, 2) => $tile::<5, 2>($($arg),*),
                (5, 1) => $tile::<5, 1>($($arg),*),
                (4, 4) => $tile::<4, 4>($($arg),*),
                (4, 3) => $tile::<4, 3>($($arg),*),
                (4, 2) => $tile::<4, 2>($($arg),*),
                (4, 1) => $tile::<4, 1>($($arg),*),
                (3, 4) => $tile::<3, 4>($($arg),*),
                (3, 3) => $tile::<3, 3>($($arg),*),
                (3, 2) => $tile::<3, 2>($($arg),*),
                (3, 1) => $tile::<3, 1>($($arg),*),
                (2, 4) => $tile::<2, 4>($($arg),*),
                (2, 3) => $tile::<2, 3>($($arg),*),
                (2, 2) => $tile::<2, 2>($($arg),*),
                (2, 1) => $tile::<2, 1>($($arg),*),
                (1, 4) => $tile::<1, 4>($($arg),*),
                (1, 3) => $tile::<1, 3>($($arg),*),
                (1, 2) => $tile::<1, 2>($($arg),*),
                _ => $tile::<1, 1>($($arg),*),
            }
        };
    }

    /// The kernels, written once over a 16-lane vector `V` (and its lane mask `M`) of the module that
    /// expands them, compiled for `$feature` with tiles of `$rows` rows x `$vecs` vectors. Every output
    /// value is the same chain of fused multiply-adds in the same order whatever the vector, so the
    /// expansions round alike, bit for bit.
    macro_rules! kernels {
        ($feature:literal, $rows:expr, $vecs:expr) => {
            use crate::fused_mlp::LANES;

            /// Rows per tile and vectors per tile.
            const ROWS: usize = $rows;
            const VECS: usize = $vecs;

            /// Calls `tile(r, n, row, column)` for each tile of an output of `rows` feature-major rows
            /// of `bp` columns: `r <= ROWS` rows from `row`, `n <= VECS` vectors from `column`
            /// (forward and input gradient; the weight gradient tiles its output along the inputs).
            #[inline(always)]
            fn for_each_tile(rows: usize, bp: usize, mut tile: impl FnMut(usize, usize, usize, usize)) {
                let mut row = 0;
                while row < rows {
                    let r = (rows - row).min(ROWS);
                    let mut column = 0;
                    while column < bp {
                        let n = ((bp - column) / LANES).min(VECS);
                        tile(r, n, row, column);
                        column += n * LANES;
                    }
                    row += r;
                }
            }

            /// Feature-major `t` (`n x bp`) into batch-major `rows` (`batch x n`), one 16 x 16 block at a
            /// time through registers ([`V::transpose16`]; gathers, one column per instruction, took 3.6
            /// cycles per value on the AVX-512 Xeon): the block's rows past `n` read as zero, and only its
            /// rows below `batch` and lanes below `n` are stored.
            #[target_feature(enable = $feature)]
            pub(in crate::fused_mlp) fn to_batch_major(
                t: &[f32],
                batch: usize,
                n: usize,
                bp: usize,
                rows: &mut [f32],
            ) {
                let batch = batch.min(bp);
                for k0 in (0..n).step_by(LANES) {
                    let lanes = (n - k0).min(LANES);
                    for b0 in (0..batch).step_by(LANES) {
                        let mut block = [V::zero(); LANES];
                        if lanes == LANES && batch - b0 >= LANES {
                            // A whole block: its 16 rows and 16 columns bounds-checked once each.
                            let src = &t[k0 * bp + b0..(k0 + LANES - 1) * bp + b0 + LANES];
                            for (i, v) in block.iter_mut().enumerate() {
                                // SAFETY: reads `src[i * bp..i * bp + 16]`, inside `src` (`i <= 15`).
                                *v = unsafe { V::load_at(src.as_ptr().add(i * bp)) };
                            }
                            let dst = &mut rows[b0 * n + k0..(b0 + LANES - 1) * n + k0 + LANES];
                            for (j, &v) in V::transpose16(&block).iter().enumerate() {
                                // SAFETY: writes `dst[j * n..j * n + 16]`, inside `dst` (`j <= 15`),
                                // borrowed uniquely.
                                unsafe { v.store_at(dst.as_mut_ptr().add(j * n)) };
                            }
                            continue;
                        }
                        for (i, v) in block.iter_mut().enumerate().take(lanes) {
                            *v = V::load(&t[(k0 + i) * bp + b0..]);
                        }
                        let columns = V::transpose16(&block);
                        for (j, &v) in columns.iter().enumerate().take(batch - b0) {
                            v.store_first(&mut rows[(b0 + j) * n + k0..], lanes);
                        }
                    }
                }
            }

            /// Batch-major `rows` (`batch x n`) into feature-major `t` (`n x bp`), a 16 x 16 block at a
            /// time through registers ([`V::transpose16`]): the block's rows past `batch` read as zero,
            /// so the padding columns come out zero.
            #[target_feature(enable = $feature)]
            pub(in crate::fused_mlp) fn to_feature_major(
                rows: &[f32],
                batch: usize,
                n: usize,
                bp: usize,
                t: &mut [f32],
            ) {
                let batch = batch.min(bp);
                for k0 in (0..n).step_by(LANES) {
                    let lanes = (n - k0).min(LANES);
                    for b0 in (0..bp).step_by(LANES) {
                        let mut block = [V::zero(); LANES];
                        for (j, v) in block.iter_mut().enumerate().take(batch.saturating_sub(b0)) {
                            *v = V::load_first(&rows[(b0 + j) * n + k0..], lanes);
                        }
                        for (i, &v) in V::transpose16(&block).iter().enumerate().take(lanes) {
                            v.store(&mut t[(k0 + i) * bp + b0..]);
                        }
                    }
                }
            }

            #[allow(
                clippy::too_many_arguments,
                reason = "one dense layer's operands and shape"
            )]
            #[target_feature(enable = $feature)]
            pub(in crate::fused_mlp) fn forward(
                w: &[f32],
                bias: &[f32],
                x_t: &[f32],
                out_t: &mut [f32],
                n_in: usize,
                n_out: usize,
                bp: usize,
                relu: bool,
            ) {
                for_each_tile(n_out, bp, |r, n, o, c| {
                    tile!(
                        forward_tile,
                        r,
                        n,
                        (w, bias, x_t, out_t, n_in, bp, o, c, relu)
                    )
                });
            }

            #[allow(clippy::too_many_arguments, reason = "one tile's operands and place")]
            #[inline]
            #[target_feature(enable = $feature)]
            fn forward_tile<const R: usize, const N: usize>(
                w: &[f32],
                bias: &[f32],
                x_t: &[f32],
                out_t: &mut [f32],
                n_in: usize,
                bp: usize,
                o: usize,
                c: usize,
                relu: bool,
            ) {
                let mut acc = [[V::zero(); N]; R];
                let mut rows: [&[f32]; R] = [&[]; R];
                for r in 0..R {
                    rows[r] = &w[(o + r) * n_in..(o + r + 1) * n_in];
                    acc[r] = [V::splat(bias[o + r]); N];
                }
                if n_in > 0 {
                    // Bounds checked once for the whole tile; the loop reads inside this slice and `rows`.
                    let x_tile = &x_t[c..(n_in - 1) * bp + c + N * LANES];
                    for k in 0..n_in {
                        let mut xv = [V::zero(); N];
                        for v in 0..N {
                            // SAFETY: reads `x_tile[k * bp + v * 16..][..16]`, below `(n_in - 1) * bp +
                            // N * 16 = x_tile.len()` (`k < n_in`, `v < N`).
                            xv[v] = unsafe { V::load_at(x_tile.as_ptr().add(k * bp + v * LANES)) };
                        }
                        for r in 0..R {
                            // SAFETY: `rows[r]` holds `n_in` weights and `k < n_in`.
                            let s = V::splat(unsafe { *rows[r].as_ptr().add(k) });
                            for v in 0..N {
                                acc[r][v] = V::fmadd(s, xv[v], acc[r][v]);
                            }
                        }
                    }
                }
                for r in 0..R {
                    let out = &mut out_t[(o + r) * bp + c..(o + r) * bp + c + N * LANES];
                    for v in 0..N {
                        let z = if relu { acc[r][v].relu() } else { acc[r][v] };
                        z.store(&mut out[v * LANES..]);
                    }
                }
            }

            #[allow(
                clippy::too_many_arguments,
                reason = "one dense layer's operands and shape"
            )]
            #[target_feature(enable = $feature)]
            pub(in crate::fused_mlp) fn input_gradient(
                w: &[f32],
                dz_t: &[f32],
                h_t: Option<&[f32]>,
                dx_t: &mut [f32],
                n_in: usize,
                n_out: usize,
                bp: usize,
            ) {
                for_each_tile(n_in, bp, |r, n, k, c| {
                    tile!(
                        input_gradient_tile,
                        r,
                        n,
                        (w, dz_t, h_t, dx_t, n_in, n_out, bp, k, c)
                    )
                });
            }

            #[allow(clippy::too_many_arguments, reason = "one tile's operands and place")]
            #[inline]
            #[target_feature(enable = $feature)]
            fn input_gradient_tile<const R: usize, const N: usize>(
                w: &[f32],
                dz_t: &[f32],
                h_t: Option<&[f32]>,
                dx_t: &mut [f32],
                n_in: usize,
                n_out: usize,
                bp: usize,
                k: usize,
                c: usize,
            ) {
                let mut acc = [[V::zero(); N]; R];
                if n_out > 0 {
                    // Bounds checked once for the whole tile; the loop reads inside these two slices.
                    let dz_tile = &dz_t[c..(n_out - 1) * bp + c + N * LANES];
                    let w_tile = &w[k..(n_out - 1) * n_in + k + R];
                    for o in 0..n_out {
                        let mut dv = [V::zero(); N];
                        for v in 0..N {
                            // SAFETY: reads `dz_tile[o * bp + v * 16..][..16]`, below `(n_out - 1) * bp
                            // + N * 16 = dz_tile.len()` (`o < n_out`, `v < N`).
                            dv[v] = unsafe { V::load_at(dz_tile.as_ptr().add(o * bp + v * LANES)) };
                        }
                        for r in 0..R {
                            // SAFETY: `o * n_in + r < (n_out - 1) * n_in + R = w_tile.len()`.
                            let s = V::splat(unsafe { *w_tile.as_ptr().add(o * n_in + r) });
                            for v in 0..N {
                                acc[r][v] = V::fmadd(s, dv[v], acc[r][v]);
                            }
                        }
                    }
                }
                for r in 0..R {
                    let at = (k + r) * bp + c;
                    let out = &mut dx_t[at..at + N * LANES];
                    for v in 0..N {
                        let g = match h_t {
                            // The ReLU's backward: keep the gradient where its output was positive.
                            Some(h) => acc[r][v].where_positive(V::load(&h[at + v * LANES..])),
                            None => acc[r][v],
                        };
                        g.store(&mut out[v * LANES..]);
                    }
                }
            }

            #[allow(
                clippy::too_many_arguments,
                reason = "one dense layer's operands and shape"
            )]
            #[target_feature(enable = $feature)]
            pub(in crate::fused_mlp) fn weight_gradient(
                dz_t: &[f32],
                x: &[f32],
                dw: &mut [f32],
                db: &mut [f32],
                n_in: usize,
                n_out: usize,
                batch: usize,
                bp: usize,
            ) {
                let mut o = 0;
                while o < n_out {
                    let r = (n_out - o).min(ROWS);
                    let mut k = 0;
                    while k < n_in {
                        let n = (n_in - k).div_ceil(LANES).min(VECS);
                        tile!(
                            weight_gradient_tile,
                            r,
                            n,
                            (dz_t, x, dw, n_in, batch, bp, o, k)
                        );
                        k += n * LANES;
                    }
                    o += r;
                }
                // The bias gradient: each row of dZ^T summed (its padding columns are zero), lane by
                // lane over its vectors and then across the lanes by [`V::sum`]'s fixed tree.
                for (o, g) in db[..n_out].iter_mut().enumerate() {
                    let row = &dz_t[o * bp..(o + 1) * bp];
                    let mut sum = V::zero();
                    for v in 0..bp / LANES {
                        sum = sum.add(V::load(&row[v * LANES..]));
                    }
                    *g = sum.sum();
                }
            }

            #[allow(clippy::too_many_arguments, reason = "one tile's operands and place")]
            #[inline]
            #[target_feature(enable = $feature)]
            fn weight_gradient_tile<const R: usize, const N: usize>(
                dz_t: &[f32],
                x: &[f32],
                dw: &mut [f32],
                n_in: usize,
                batch: usize,
                bp: usize,
                o: usize,
                k: usize,
            ) {
                // The tile's columns `k..k + width` of every input row, in vectors of which only the
                // last may be partial (the caller makes `N = ceil(width / 16)`).
                let width = (n_in - k).min(N * LANES);
                let mut lanes = [LANES; N];
                let mut masks = [M::first(LANES); N];
                for v in 0..N {
                    lanes[v] = (width - v * LANES).min(LANES);
                    masks[v] = M::first(lanes[v]);
                }
                if batch == 0 {
                    return;
                }
                // Bounds checked once for the whole tile; the loop reads inside these two slices only.
                let x_tile = &x[k..(batch - 1) * n_in + k + width];
                let dz_tile = &dz_t[o * bp..(o + R - 1) * bp + batch];
                let mut acc = [[V::zero(); N]; R];
                for b in 0..batch {
                    let mut xv = [V::zero(); N];
                    for v in 0..N {
                        // SAFETY: the enabled lanes are `b * n_in + v * 16 + (0..lanes[v])`, all below
                        // `b * n_in + width <= x_tile.len()` (`b < batch`); the offset itself is inside.
                        xv[v] =
                            unsafe { V::load_masked_at(x_tile.as_ptr().add(b * n_in + v * LANES), masks[v]) };
                    }
                    for r in 0..R {
                        // SAFETY: `r * bp + b < (R - 1) * bp + batch = dz_tile.len()`.
                        let s = V::splat(unsafe { *dz_tile.as_ptr().add(r * bp + b) });
                        for v in 0..N {
                            acc[r][v] = V::fmadd(s, xv[v], acc[r][v]);
                        }
                    }
                }
                for r in 0..R {
                    let at = (o + r) * n_in + k;
                    let out = &mut dw[at..at + width];
                    for v in 0..N {
                        acc[r][v].store_first(&mut out[v * LANES..], lanes[v]);
                    }
                }
            }
        };
    }

    /// The kernels on AVX-512F: a vector is one `zmm` register; tiles of 4 x 4 vectors, 16
    /// accumulators, 4 vector loads and 4 broadcasts per 16 multiply-adds (two FMA units at latency 4
    /// need 8 chains in flight).
    pub(super) mod avx512 {
        use std::arch::x86_64::{
            __m512, _CMP_GT_OQ, _mm512_add_ps, _mm512_cmp_ps_mask, _mm512_fmadd_ps, _mm512_loadu_ps,
            _mm512_mask_storeu_ps, _mm512_maskz_loadu_ps, _mm512_maskz_mov_ps, _mm512_max_ps,
            _mm512_reduce_add_ps, _mm512_set1_ps, _mm512_setzero_ps, _mm512_shuffle_f32x4, _mm512_shuffle_ps,
            _mm512_storeu_ps, _mm512_unpackhi_ps, _mm512_unpacklo_ps,
        };

        /// See [`crate::fused_mlp::FusedCpu::fma_chains`]: one register per chain.
        #[target_feature(enable = "avx512f")]
        pub(in crate::fused_mlp) fn fma_chains(iterations: usize) -> f32 {
            const CHAINS: usize = crate::fused_mlp::Isa::Avx512.fma_probe_shape().chains;
            let (a, b) = (_mm512_set1_ps(0.999_999), _mm512_set1_ps(1e-7));
            let mut chains = [_mm512_setzero_ps(); CHAINS];
            for _ in 0..iterations {
                for v in &mut chains {
                    *v = _mm512_fmadd_ps(*v, a, b);
                }
            }
            chains.iter().map(|&v| _mm512_reduce_add_ps(v)).sum()
        }

        /// 16 `f32` lanes in one register.
        #[derive(Clone, Copy)]
        pub(in crate::fused_mlp) struct V(__m512);

        /// The lanes a masked load or store touches.
        #[derive(Clone, Copy)]
        pub(in crate::fused_mlp) struct M(u16);

        impl M {
            /// Lanes `0..n` (`n <= 16`).
            #[inline]
            #[target_feature(enable = "avx512f")]
            pub fn first(n: usize) -> Self {
                Self(if n >= 16 { u16::MAX } else { (1u16 << n) - 1 })
            }
        }

        impl V {
            #[inline]
            #[target_feature(enable = "avx512f")]
            pub fn zero() -> Self {
                Self(_mm512_setzero_ps())
            }

            #[inline]
            #[target_feature(enable = "avx512f")]
            pub fn splat(x: f32) -> Self {
                Self(_mm512_set1_ps(x))
            }

            /// The first 16 values of `s`.
            #[inline]
            #[target_feature(enable = "avx512f")]
            pub fn load(s: &[f32]) -> Self {
                let s = &s[..16];
                // SAFETY: `s` holds 16 readable `f32`.
                unsafe { Self::load_at(s.as_ptr()) }
            }

            /// # Safety
            /// `p..p + 16` is readable.
            #[inline]
            #[target_feature(enable = "avx512f")]
            pub unsafe fn load_at(p: *const f32) -> Self {
                // SAFETY: the caller's contract.
                Self(unsafe { _mm512_loadu_ps(p) })
            }

            /// The first `n <= 16` values of `s`, the other lanes zero.
            #[inline]
            #[target_feature(enable = "avx512f")]
            pub fn load_first(s: &[f32], n: usize) -> Self {
                let s = &s[..n];
                // SAFETY: `s` holds `n` readable values; only lanes `0..n` are read.
                unsafe { Self::load_masked_at(s.as_ptr(), M::first(n)) }
            }

            /// # Safety
            /// Every lane of `m` is readable from `p`.
            #[inline]
            #[target_feature(enable = "avx512f")]
            pub unsafe fn load_masked_at(p: *const f32, m: M) -> Self {
                // SAFETY: the caller's contract; masked-off lanes are not read.
                Self(unsafe { _mm512_maskz_loadu_ps(m.0, p) })
            }

            /// Into the first 16 values of `s`.
            #[inline]
            #[target_feature(enable = "avx512f")]
            pub fn store(self, s: &mut [f32]) {
                let s = &mut s[..16];
                // SAFETY: `s` holds 16 writable `f32`, borrowed uniquely.
                unsafe { self.store_at(s.as_mut_ptr()) }
            }

            /// # Safety
            /// `p..p + 16` is writable and not aliased.
            #[inline]
            #[target_feature(enable = "avx512f")]
            pub unsafe fn store_at(self, p: *mut f32) {
                // SAFETY: the caller's contract.
                unsafe { _mm512_storeu_ps(p, self.0) }
            }

            /// Lanes `0..n` (`n <= 16`) into the first `n` values of `s`.
            #[inline]
            #[target_feature(enable = "avx512f")]
            pub fn store_first(self, s: &mut [f32], n: usize) {
                let s = &mut s[..n];
                // SAFETY: `s` holds `n` writable values; only lanes `0..n` are written.
                unsafe { _mm512_mask_storeu_ps(s.as_mut_ptr(), M::first(n).0, self.0) }
            }

            /// `a * b + c`, rounded once.
            #[inline]
            #[target_feature(enable = "avx512f")]
            pub fn fmadd(a: Self, b: Self, c: Self) -> Self {
                Self(_mm512_fmadd_ps(a.0, b.0, c.0))
            }

            #[inline]
            #[target_feature(enable = "avx512f")]
            pub fn add(self, other: Self) -> Self {
                Self(_mm512_add_ps(self.0, other.0))
            }

            /// `max(self, 0)` as `maxps` (zero for NaN and for -0).
            #[inline]
            #[target_feature(enable = "avx512f")]
            pub fn relu(self) -> Self {
                Self(_mm512_max_ps(self.0, _mm512_setzero_ps()))
            }

            /// `self` where `h > 0`, else 0.
            #[inline]
            #[target_feature(enable = "avx512f")]
            pub fn where_positive(self, h: Self) -> Self {
                let positive = _mm512_cmp_ps_mask::<_CMP_GT_OQ>(h.0, _mm512_setzero_ps());
                Self(_mm512_maskz_mov_ps(positive, self.0))
            }

            /// The lanes' sum as `_mm512_reduce_add_ps` adds them: lanes `i` and `i + 8`, then `i` and
            /// `i + 4`, then `i` and `i + 2`, then the two left.
            #[inline]
            #[target_feature(enable = "avx512f")]
            pub fn sum(self) -> f32 {
                _mm512_reduce_add_ps(self.0)
            }

            /// The 16 x 16 transpose of `r` (row `i` lane `j` becomes row `j` lane `i`) in 64 shuffles:
            /// pairs of rows interleaved, then fours, within each 128-bit lane, then the 128-bit lanes
            /// regrouped.
            #[inline]
            #[target_feature(enable = "avx512f")]
            pub fn transpose16(r: &[Self; 16]) -> [Self; 16] {
                let mut t = [_mm512_setzero_ps(); 16];
                for i in (0..16).step_by(2) {
                    t[i] = _mm512_unpacklo_ps(r[i].0, r[i + 1].0);
                    t[i + 1] = _mm512_unpackhi_ps(r[i].0, r[i + 1].0);
                }
                // u[4g + q], lane L: column 4L + q of rows 4g..4g + 4.
                let mut u = [_mm512_setzero_ps(); 16];
                for g in (0..16).step_by(4) {
                    u[g] = _mm512_shuffle_ps::<0x44>(t[g], t[g + 2]);
                    u[g + 1] = _mm512_shuffle_ps::<0xEE>(t[g], t[g + 2]);
                    u[g + 2] = _mm512_shuffle_ps::<0x44>(t[g + 1], t[g + 3]);
                    u[g + 3] = _mm512_shuffle_ps::<0xEE>(t[g + 1], t[g + 3]);
                }
                let mut c = [Self::zero(); 16];
                for q in 0..4 {
                    let (a, b, cc, d) = (u[q], u[4 + q], u[8 + q], u[12 + q]);
                    let v0 = _mm512_shuffle_f32x4::<0x88>(a, b);
                    let v1 = _mm512_shuffle_f32x4::<0xDD>(a, b);
                    let w0 = _mm512_shuffle_f32x4::<0x88>(cc, d);
                    let w1 = _mm512_shuffle_f32x4::<0xDD>(cc, d);
                    c[q] = Self(_mm512_shuffle_f32x4::<0x88>(v0, w0));
                    c[8 + q] = Self(_mm512_shuffle_f32x4::<0xDD>(v0, w0));
                    c[4 + q] = Self(_mm512_shuffle_f32x4::<0x88>(v1, w1));
                    c[12 + q] = Self(_mm512_shuffle_f32x4::<0xDD>(v1, w1));
                }
                c
            }
        }

        kernels!("avx512f", 4, 4);
    }

    /// The kernels on AVX2 and FMA: a vector is two `ymm` registers (lanes 0-7 and 8-15); tiles of 4
    /// rows x 1 vector, 8 accumulator registers of the 16, 2 loads and 4 broadcasts per 8
    /// multiply-adds (two FMA units at latency 4 need 8 chains in flight).
    pub(super) mod avx2 {
        use std::arch::x86_64::{
            __m256, __m256i, _CMP_GT_OQ, _mm_add_ps, _mm_add_ss, _mm_cvtss_f32, _mm_movehdup_ps,
            _mm_movehl_ps, _mm256_add_ps, _mm256_and_ps, _mm256_castps256_ps128, _mm256_cmp_ps,
            _mm256_cmpgt_epi32, _mm256_extractf128_ps, _mm256_fmadd_ps, _mm256_loadu_ps, _mm256_maskload_ps,
            _mm256_maskstore_ps, _mm256_max_ps, _mm256_permute2f128_ps, _mm256_set1_epi32, _mm256_set1_ps,
            _mm256_setr_epi32, _mm256_setzero_ps, _mm256_shuffle_ps, _mm256_storeu_ps, _mm256_unpackhi_ps,
            _mm256_unpacklo_ps,
        };

        /// See [`crate::fused_mlp::FusedCpu::fma_chains`]: one 8-lane register per chain.
        #[target_feature(enable = "avx2,fma")]
        pub(in crate::fused_mlp) fn fma_chains(iterations: usize) -> f32 {
            const CHAINS: usize = crate::fused_mlp::Isa::Avx2.fma_probe_shape().chains;
            let (a, b) = (_mm256_set1_ps(0.999_999), _mm256_set1_ps(1e-7));
            let mut chains = [_mm256_setzero_ps(); CHAINS];
            for _ in 0..iterations {
                for v in &mut chains {
                    *v = _mm256_fmadd_ps(*v, a, b);
                }
            }
            let mut lanes = [0.0f32; 8];
            let mut total = 0.0;
            for v in chains {
                // SAFETY: `lanes` holds 8 writable `f32`.
                unsafe { _mm256_storeu_ps(lanes.as_mut_ptr(), v) };
                total += lanes.iter().sum::<f32>();
            }
            total
        }

        /// 16 `f32` lanes in two registers, lanes 0-7 then 8-15.
        #[derive(Clone, Copy)]
        pub(in crate::fused_mlp) struct V([__m256; 2]);

        /// The lanes a masked load or store touches, as the sign bits of two integer vectors.
        #[derive(Clone, Copy)]
        pub(in crate::fused_mlp) struct M([__m256i; 2]);

        impl M {
            /// Lanes `0..n` (`n <= 16`).
            #[inline]
            #[target_feature(enable = "avx2,fma")]
            pub fn first(n: usize) -> Self {
                let n = n.min(16) as i32;
                let index = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
                Self([
                    _mm256_cmpgt_epi32(_mm256_set1_epi32(n), index),
                    _mm256_cmpgt_epi32(_mm256_set1_epi32(n - 8), index),
                ])
            }
        }

        impl V {
            #[inline]
            #[target_feature(enable = "avx2,fma")]
            pub fn zero() -> Self {
                Self([_mm256_setzero_ps(); 2])
            }

            #[inline]
            #[target_feature(enable = "avx2,fma")]
            pub fn splat(x: f32) -> Self {
                Self([_mm256_set1_ps(x); 2])
            }

            /// The first 16 values of `s`.
            #[inline]
            #[target_feature(enable = "avx2,fma")]
            pub fn load(s: &[f32]) -> Self {
                let s = &s[..16];
                // SAFETY: `s` holds 16 readable `f32`.
                unsafe { Self::load_at(s.as_ptr()) }
            }

            /// # Safety
            /// `p..p + 16` is readable.
            #[inline]
            #[target_feature(enable = "avx2,fma")]
            pub unsafe fn load_at(p: *const f32) -> Self {
                // SAFETY: the caller's contract.
                unsafe { Self([_mm256_loadu_ps(p), _mm256_loadu_ps(p.add(8))]) }
            }

            /// The first `n <= 16` values of `s`, the other lanes zero.
            #[inline]
            #[target_feature(enable = "avx2,fma")]
            pub fn load_first(s: &[f32], n: usize) -> Self {
                let s = &s[..n];
                // SAFETY: `s` holds `n` readable values; only lanes `0..n` are read.
                unsafe { Self::load_masked_at(s.as_ptr(), M::first(n)) }
            }

            /// # Safety
            /// Every lane of `m` is readable from `p`.
            #[inline]
            #[target_feature(enable = "avx2,fma")]
            pub unsafe fn load_masked_at(p: *const f32, m: M) -> Self {
                // SAFETY: the caller's contract; masked-off lanes are not read (and do not fault), and
                // the upper half's address is only formed, never dereferenced, when all its lanes are off.
                unsafe {
                    Self([
                        _mm256_maskload_ps(p, m.0[0]),
                        _mm256_maskload_ps(p.wrapping_add(8), m.0[1]),
                    ])
                }
            }

            /// Into the first 16 values of `s`.
            #[inline]
            #[target_feature(enable = "avx2,fma")]
            pub fn store(self, s: &mut [f32]) {
                let s = &mut s[..16];
                // SAFETY: `s` holds 16 writable `f32`, borrowed uniquely.
                unsafe { self.store_at(s.as_mut_ptr()) }
            }

            /// # Safety
            /// `p..p + 16` is writable and not aliased.
            #[inline]
            #[target_feature(enable = "avx2,fma")]
            pub unsafe fn store_at(self, p: *mut f32) {
                // SAFETY: the caller's contract.
                unsafe {
                    _mm256_storeu_ps(p, self.0[0]);
                    _mm256_storeu_ps(p.add(8), self.0[1]);
                }
            }

            /// Lanes `0..n` (`n <= 16`) into the first `n` values of `s`.
            #[inline]
            #[target_feature(enable = "avx2,fma")]
            pub fn store_first(self, s: &mut [f32], n: usize) {
                let s = &mut s[..n];
                let m = M::first(n);
                let p = s.as_mut_ptr();
                // SAFETY: `s` holds `n` writable values; only lanes `0..n` are written (the upper
                // half's address is only formed, never written through, when all its lanes are off).
                unsafe {
                    _mm256_maskstore_ps(p, m.0[0], self.0[0]);
                    _mm256_maskstore_ps(p.wrapping_add(8), m.0[1], self.0[1]);
                }
            }

            /// `a * b + c`, rounded once.
            #[inline]
            #[target_feature(enable = "avx2,fma")]
            pub fn fmadd(a: Self, b: Self, c: Self) -> Self {
                Self([
                    _mm256_fmadd_ps(a.0[0], b.0[0], c.0[0]),
                    _mm256_fmadd_ps(a.0[1], b.0[1], c.0[1]),
                ])
            }

            #[inline]
            #[target_feature(enable = "avx2,fma")]
            pub fn add(self, other: Self) -> Self {
                Self([
                    _mm256_add_ps(self.0[0], other.0[0]),
                    _mm256_add_ps(self.0[1], other.0[1]),
                ])
            }

            /// `max(self, 0)` as `maxps` (zero for NaN and for -0).
            #[inline]
            #[target_feature(enable = "avx2,fma")]
            pub fn relu(self) -> Self {
                let zero = _mm256_setzero_ps();
                Self([_mm256_max_ps(self.0[0], zero), _mm256_max_ps(self.0[1], zero)])
            }

            /// `self` where `h > 0`, else 0.
            #[inline]
            #[target_feature(enable = "avx2,fma")]
            pub fn where_positive(self, h: Self) -> Self {
                let zero = _mm256_setzero_ps();
                let keep = |g: __m256, h: __m256| _mm256_and_ps(_mm256_cmp_ps::<_CMP_GT_OQ>(h, zero), g);
                Self([keep(self.0[0], h.0[0]), keep(self.0[1], h.0[1])])
            }

            /// The lanes' sum in `_mm512_reduce_add_ps`'s order (so that both kernels round alike):
            /// lanes `i` and `i + 8`, then `i` and `i + 4`, then `i` and `i + 2`, then the two left.
            #[inline]
            #[target_feature(enable = "avx2,fma")]
            pub fn sum(self) -> f32 {
                let s8 = _mm256_add_ps(self.0[0], self.0[1]);
                let s4 = _mm_add_ps(_mm256_castps256_ps128(s8), _mm256_extractf128_ps::<1>(s8));
                let s2 = _mm_add_ps(s4, _mm_movehl_ps(s4, s4));
                _mm_cvtss_f32(_mm_add_ss(s2, _mm_movehdup_ps(s2)))
            }

            /// The 16 x 16 transpose of `r` (row `i` lane `j` becomes row `j` lane `i`) as four 8 x 8
            /// transposes of its quarters ([`transpose8`]), the off-diagonal two swapped.
            #[inline]
            #[target_feature(enable = "avx2,fma")]
            pub fn transpose16(r: &[Self; 16]) -> [Self; 16] {
                let quarter =
                    |rows: usize, half: usize| transpose8(std::array::from_fn(|i| r[rows + i].0[half]));
                let (top_lo, top_hi) = (quarter(0, 0), quarter(0, 1));
                let (bottom_lo, bottom_hi) = (quarter(8, 0), quarter(8, 1));
                std::array::from_fn(|j| {
                    if j < 8 {
                        Self([top_lo[j], bottom_lo[j]])
                    } else {
                        Self([top_hi[j - 8], bottom_hi[j - 8]])
                    }
                })
            }
        }

        /// The 8 x 8 transpose of `r` in 24 shuffles: pairs of rows interleaved, then fours, within
        /// each 128-bit half, then the halves regrouped.
        #[inline]
        #[target_feature(enable = "avx2,fma")]
        fn transpose8(r: [__m256; 8]) -> [__m256; 8] {
            let mut t = [_mm256_setzero_ps(); 8];
            for i in (0..8).step_by(2) {
                t[i] = _mm256_unpacklo_ps(r[i], r[i + 1]);
                t[i + 1] = _mm256_unpackhi_ps(r[i], r[i + 1]);
            }
            // u[4g + q], half H: column 4H + q of rows 4g..4g + 4.
            let mut u = [_mm256_setzero_ps(); 8];
            for g in (0..8).step_by(4) {
                u[g] = _mm256_shuffle_ps::<0x44>(t[g], t[g + 2]);
                u[g + 1] = _mm256_shuffle_ps::<0xEE>(t[g], t[g + 2]);
                u[g + 2] = _mm256_shuffle_ps::<0x44>(t[g + 1], t[g + 3]);
                u[g + 3] = _mm256_shuffle_ps::<0xEE>(t[g + 1], t[g + 3]);
            }
            let mut c = [_mm256_setzero_ps(); 8];
            for q in 0..4 {
                c[q] = _mm256_permute2f128_ps::<0x20>(u[q], u[4 + q]);
                c[4 + q] = _mm256_permute2f128_ps::<0x31>(u[q], u[4 + q]);
            }
            c
        }

        kernels!("avx2,fma", 6, 1);
    }
}

/// The feature-major buffers of one batch for the fused kernel, beside [`crate::network::Activations`]'
/// batch-major `layers` (whose first entry is the input and last the output, as in the generic path;
/// the hidden entries are filled by the backward pass, which needs them for the weight gradients).
#[derive(Debug, Clone)]
pub(crate) struct FusedActs {
    cpu: FusedCpu,
    /// The batch rounded up to whole vectors.
    bp: usize,
    /// `t[l]`: dense layer `l`'s input, `sizes[l] x bp` (`t[0]` the observations); the last the output.
    t: Vec<Aligned>,
    /// Back-propagated gradients, `width x bp`, two buffers swapped layer by layer.
    grad_a: Aligned,
    grad_b: Aligned,
}

impl FusedActs {
    /// The instruction set these buffers' kernels run on.
    pub fn isa(&self) -> Isa {
        self.cpu.isa()
    }

    /// Buffers for `batch` rows of an MLP with dense widths `sizes`.
    pub fn new(cpu: FusedCpu, sizes: &[usize], batch: usize) -> Self {
        let bp = padded(batch);
        let widest = sizes.iter().copied().max().unwrap_or(0);
        Self {
            cpu,
            bp,
            t: sizes.iter().map(|&n| Aligned::zeros(n * bp)).collect(),
            grad_a: Aligned::zeros(widest * bp),
            grad_b: Aligned::zeros(widest * bp),
        }
    }

    /// The forward pass of `batch` rows `layers[0]` through the dense layers (`sizes`, the flat
    /// `params` at `weights[l]` and `biases[l]`), the output rows into `layers[last]`.
    pub fn forward(
        &mut self,
        arch: &crate::architecture::Architecture,
        params: &[f32],
        layers: &mut [Aligned],
        batch: usize,
    ) {
        let bp = self.bp;
        let sizes = arch.sizes();
        let last = arch.num_layers() - 1;
        (self.cpu).to_feature_major(&layers[0], batch, sizes[0], bp, &mut self.t[0]);
        for l in 0..arch.num_layers() {
            let (n_in, n_out) = arch.layer_dims(l);
            let (before, after) = self.t.split_at_mut(l + 1);
            self.cpu.forward(
                &params[arch.weight_range(l)],
                &params[arch.bias_range(l)],
                &before[l],
                &mut after[0],
                n_in,
                n_out,
                bp,
                l < last,
            );
        }
        let n_last = arch.output_len();
        (self.cpu).to_batch_major(&self.t[last + 1], batch, n_last, bp, &mut layers[last + 1]);
    }

    /// Back-propagates `grad_output` (`batch x n_actions`) through the last [`FusedActs::forward`],
    /// writing every dense layer's weight and bias gradient into `grads`.
    pub fn backward(
        &mut self,
        arch: &crate::architecture::Architecture,
        params: &[f32],
        layers: &mut [Aligned],
        batch: usize,
        grad_output: &[f32],
        grads: &mut [f32],
    ) {
        let bp = self.bp;
        let n_last = arch.output_len();
        (self.cpu).to_feature_major(grad_output, batch, n_last, bp, &mut self.grad_a);
        for l in (0..arch.num_layers()).rev() {
            let (n_in, n_out) = arch.layer_dims(l);
            if l > 0 {
                // The weight gradient takes this layer's input batch-major.
                self.cpu
                    .to_batch_major(&self.t[l], batch, n_in, bp, &mut layers[l]);
            }
            let (grad_weight, grad_bias) =
                grads[arch.weight_range(l).start..arch.bias_range(l).end].split_at_mut(n_in * n_out);
            self.cpu.weight_gradient(
                &self.grad_a[..n_out * bp],
                &layers[l][..batch * n_in],
                grad_weight,
                grad_bias,
                n_in,
                n_out,
                batch,
                bp,
            );
            if l > 0 {
                self.cpu.input_gradient(
                    &params[arch.weight_range(l)],
                    &self.grad_a[..n_out * bp],
                    Some(&self.t[l]),
                    &mut self.grad_b[..n_in * bp],
                    n_in,
                    n_out,
                    bp,
                );
                std::mem::swap(&mut self.grad_a, &mut self.grad_b);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    use super::*;
    use crate::architecture::Architecture;
    use crate::network::{Activations, Kernel, backward, forward};

    /// Every fused kernel this CPU can run.
    fn fused_cpus() -> Vec<FusedCpu> {
        [Isa::Avx512, Isa::Avx2]
            .into_iter()
            .filter_map(FusedCpu::with)
            .collect()
    }

    /// The fused kernels of this CPU, as [`Kernel`]s.
    fn fused_kernels() -> Vec<Kernel> {
        fused_cpus()
            .into_iter()
            .map(|cpu| Kernel::fused(cpu.isa()))
            .collect()
    }

    #[test]
    fn the_fma_probe_computes_its_chains_and_counts_its_flops() {
        let Some(best) = FusedCpu::detect() else {
            assert_eq!(fma_probe(10), None);
            return;
        };
        for cpu in fused_cpus() {
            // v <- 0.999999 v + 1e-7 from 0, 1000 times: 1e-7 (1 - a^1000) / (1 - a) in every lane and
            // chain.
            let a = 0.999_999_f64;
            let lane = 1e-7 * (1.0 - a.powi(1000)) / (1.0 - a);
            let shape = cpu.isa().fma_probe_shape();
            let expected = lane * (shape.chains * shape.lanes) as f64;
            let got = f64::from(cpu.fma_chains(1000));
            assert!(
                (got - expected).abs() < 1e-4 * expected,
                "{:?}: {got} against {expected}",
                cpu.isa()
            );
        }
        let per_round = match best.isa() {
            Isa::Avx512 => 16 * 16,
            Isa::Avx2 => 12 * 8,
        };
        let shape = best.isa().fma_probe_shape();
        assert_eq!(fma_probe_shape(), Some(shape));
        assert_eq!(shape.chains * shape.lanes, per_round);
        assert_eq!(fma_probe(10), Some(10.0 * per_round as f64 * 2.0));
    }

    #[test]
    fn the_dense_forward_probe_counts_the_flops_of_its_batch() {
        if FusedCpu::detect().is_none() {
            assert_eq!(dense_forward_probe(128, 128, 64, 3), None);
            return;
        }
        assert_eq!(
            dense_forward_probe(128, 128, 64, 3),
            Some(3.0 * 2.0 * 128.0 * 128.0 * 64.0)
        );
        // The padding columns of a batch that is not a whole number of vectors are not counted.
        assert_eq!(
            dense_forward_probe(14, 5, 10, 2),
            Some(2.0 * 2.0 * 14.0 * 5.0 * 10.0)
        );
    }

    /// The sum of `lanes` as the kernels' [`FusedCpu::weight_gradient`] takes it across a vector: lanes
    /// `i` and `i + 8`, then `i` and `i + 4`, then `i` and `i + 2`, then the two left.
    fn tree_sum(lanes: [f32; LANES]) -> f32 {
        let s8: [f32; 8] = std::array::from_fn(|i| lanes[i] + lanes[i + 8]);
        let s4: [f32; 4] = std::array::from_fn(|i| s8[i] + s8[i + 4]);
        let s2: [f32; 2] = std::array::from_fn(|i| s4[i] + s4[i + 2]);
        s2[0] + s2[1]
    }

    /// Each fused kernel against one scalar model of the order the kernels promise (each output one
    /// chain of `f32::mul_add` over the inner index in order, ReLU as `maxps`, the bias gradient's lanes
    /// summed over the vectors and then by [`tree_sum`]), bit for bit, on shapes with every tile
    /// remainder. Both kernels matching the one model is what makes their numbers the same.
    #[test]
    fn every_fused_kernel_rounds_as_one_scalar_model_bit_for_bit() {
        let cpus = fused_cpus();
        if cpus.is_empty() {
            return;
        }
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        for (n_in, n_out, batch) in [
            (128, 128, 64),
            (14, 5, 64),
            (33, 7, 5),
            (1, 1, 1),
            (40, 17, 37),
            (16, 4, 16),
        ] {
            let bp = padded(batch);
            let mut random = |n: usize| -> Vec<f32> { (0..n).map(|_| rng.random_range(-1.0..1.0)).collect() };
            let w = random(n_in * n_out);
            let bias = random(n_out);
            // Feature-major operands with zero padding columns, as the kernels keep them.
            let pad = |mut t: Vec<f32>, rows: usize| {
                for r in 0..rows {
                    t[r * bp + batch..(r + 1) * bp].fill(0.0);
                }
                t
            };
            let x_t = pad(random(n_in * bp), n_in);
            let dz_t = pad(random(n_out * bp), n_out);
            let h_t = pad(random(n_in * bp), n_in);
            let x: Vec<f32> = (0..batch * n_in)
                .map(|i| x_t[(i % n_in) * bp + i / n_in])
                .collect();

            let mut model_out = vec![0.0; n_out * bp];
            for o in 0..n_out {
                for b in 0..bp {
                    let z = (0..n_in).fold(bias[o], |acc, k| w[o * n_in + k].mul_add(x_t[k * bp + b], acc));
                    model_out[o * bp + b] = if z > 0.0 { z } else { 0.0 };
                }
            }
            let mut model_dx = vec![0.0; n_in * bp];
            for k in 0..n_in {
                for b in 0..bp {
                    let g = (0..n_out).fold(0.0f32, |acc, o| w[o * n_in + k].mul_add(dz_t[o * bp + b], acc));
                    model_dx[k * bp + b] = if h_t[k * bp + b] > 0.0 { g } else { 0.0 };
                }
            }
            let mut model_dw = vec![0.0; n_out * n_in];
            let mut model_db = vec![0.0; n_out];
            for o in 0..n_out {
                for k in 0..n_in {
                    model_dw[o * n_in + k] =
                        (0..batch).fold(0.0f32, |acc, b| dz_t[o * bp + b].mul_add(x[b * n_in + k], acc));
                }
                let lanes: [f32; LANES] = std::array::from_fn(|j| {
                    (0..bp / LANES).fold(0.0f32, |acc, v| acc + dz_t[o * bp + v * LANES + j])
                });
                model_db[o] = tree_sum(lanes);
            }

            let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            for &cpu in &cpus {
                let shape = (cpu.isa(), n_in, n_out, batch);
                let mut out = vec![f32::NAN; n_out * bp];
                cpu.forward(&w, &bias, &x_t, &mut out, n_in, n_out, bp, true);
                assert_eq!(bits(&out), bits(&model_out), "{shape:?}: forward");
                let mut dx = vec![f32::NAN; n_in * bp];
                cpu.input_gradient(&w, &dz_t, Some(&h_t), &mut dx, n_in, n_out, bp);
                assert_eq!(bits(&dx), bits(&model_dx), "{shape:?}: input gradient");
                let (mut dw, mut db) = (vec![f32::NAN; n_out * n_in], vec![f32::NAN; n_out]);
                cpu.weight_gradient(&dz_t, &x, &mut dw, &mut db, n_in, n_out, batch, bp);
                assert_eq!(bits(&dw), bits(&model_dw), "{shape:?}: weight gradient");
                assert_eq!(bits(&db), bits(&model_db), "{shape:?}: bias gradient");
            }
            // The model computes something: not every output is clipped to zero.
            assert!(model_out.iter().any(|&z| z > 1e-3), "{n_in} x {n_out}");
        }
    }

    /// Where the CPU has both fused kernels, 40 training steps of the paper's network under each leave
    /// the same weights, bit for bit.
    #[test]
    fn both_fused_kernels_train_to_the_same_bits() {
        let kernels = fused_kernels();
        if kernels.len() < 2 {
            return;
        }
        let config = crate::DqnConfig {
            hidden_sizes: vec![128, 128],
            batch_size: 64,
            ..Default::default()
        };
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let batches: Vec<crate::Batch> = (0..40)
            .map(|_| crate::tests::random_batch(&mut rng, 64, 14, 5))
            .collect();
        let trained: Vec<Vec<u32>> = kernels
            .iter()
            .map(|&kernel| {
                let mut dqn = crate::Dqn::new(14, 5, &config, 8).unwrap();
                dqn.set_kernel(kernel).unwrap();
                for batch in &batches {
                    dqn.train_on_batch(batch).unwrap();
                }
                dqn.parameters().iter().map(|p| p.to_bits()).collect()
            })
            .collect();
        assert_eq!(trained[0], trained[1]);
    }

    /// Each fused kernel against the generic one (gemm, the path the candle comparisons pinned first)
    /// on fixed random weights and inputs: outputs and every parameter gradient within 1e-5, for
    /// shapes that exercise every tile remainder (batches not a multiple of 16, widths not a multiple
    /// of 4 or 16, one hidden layer or three).
    #[test]
    fn fused_forward_and_backward_match_the_generic_kernel() {
        let kernels = fused_kernels();
        if kernels.is_empty() {
            // Nothing to compare on this CPU: every network runs the generic kernel.
            assert_eq!(Kernel::best(&Architecture::new(3, &[8], 2)), Kernel::Generic);
            return;
        }
        assert_eq!(Kernel::best(&Architecture::new(3, &[8], 2)), kernels[0]);
        for kernel in kernels {
            let mut rng = ChaCha8Rng::seed_from_u64(5);
            for (obs, hidden, actions, batch) in [
                (14, vec![128, 128], 5, 64),
                (7, vec![16, 16], 4, 16),
                (3, vec![33], 2, 5),
                (21, vec![40, 17, 9], 3, 37),
                (1, vec![1], 1, 1),
            ] {
                let arch = Architecture::new(obs, &hidden, actions);
                let params = arch.init_params(&mut ChaCha8Rng::seed_from_u64(obs as u64));
                let mut fused = Activations::with_kernel(&arch, batch, kernel);
                let mut generic = Activations::with_kernel(&arch, batch, Kernel::Generic);
                assert_eq!(fused.kernel(), kernel);
                assert_eq!(generic.kernel(), Kernel::Generic);
                let input: Vec<f32> = (0..batch * obs).map(|_| rng.random_range(-1.0..1.0)).collect();
                fused.input_mut().copy_from_slice(&input);
                generic.input_mut().copy_from_slice(&input);
                forward(&arch, &params, &mut fused).unwrap();
                forward(&arch, &params, &mut generic).unwrap();
                let worst = |a: &[f32], b: &[f32]| {
                    assert_eq!(a.len(), b.len());
                    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0f32, f32::max)
                };
                let shape = (kernel, obs, &hidden, actions, batch);
                assert!(
                    worst(fused.output(), generic.output()) <= 1e-5,
                    "{shape:?}: outputs"
                );
                // Outputs of a ReLU network are not all zero: the comparison compares something.
                assert!(generic.output().iter().any(|&q| q.abs() > 1e-3), "{shape:?}");
                let grad_output: Vec<f32> = (0..batch * actions)
                    .map(|_| rng.random_range(-1.0..1.0))
                    .collect();
                let mut g_fused = vec![f32::NAN; arch.num_params()];
                let mut g_generic = vec![0.0; arch.num_params()];
                backward(&arch, &params, &mut fused, &grad_output, &mut g_fused).unwrap();
                backward(&arch, &params, &mut generic, &grad_output, &mut g_generic).unwrap();
                // Every gradient written (NaN-filled before), and equal to the generic one.
                assert!(g_fused.iter().all(|g| g.is_finite()), "{shape:?}");
                assert!(worst(&g_fused, &g_generic) <= 1e-5, "{shape:?}: gradients");
                assert!(g_generic.iter().any(|&g| g.abs() > 1e-3), "{shape:?}");
            }
        }
    }

    #[test]
    fn the_register_transposes_move_every_value_as_the_plain_loops_do() {
        for cpu in fused_cpus() {
            let mut rng = ChaCha8Rng::seed_from_u64(3);
            // Whole blocks, partial widths and batches on either side of 16, and one value.
            for (batch, n) in [
                (64, 128),
                (1, 1),
                (15, 14),
                (16, 16),
                (17, 33),
                (40, 5),
                (64, 7),
                (9, 8),
            ] {
                let shape = (cpu.isa(), batch, n);
                let bp = padded(batch);
                let t: Vec<f32> = (0..n * bp).map(|_| rng.random_range(-1.0..1.0)).collect();
                let mut plain = vec![f32::NAN; batch * n];
                let mut fused = vec![f32::NAN; batch * n + 3];
                to_batch_major(&t, batch, n, bp, &mut plain);
                cpu.to_batch_major(&t, batch, n, bp, &mut fused);
                assert_eq!(&fused[..batch * n], &plain[..], "{shape:?}");
                // Nothing past the output is written.
                assert!(fused[batch * n..].iter().all(|x| x.is_nan()), "{shape:?}");
                // And back, the padding columns zeroed.
                let mut plain_t = vec![f32::NAN; n * bp];
                let mut fused_t = vec![f32::NAN; n * bp + 3];
                to_feature_major(&plain, batch, n, bp, &mut plain_t);
                cpu.to_feature_major(&plain, batch, n, bp, &mut fused_t);
                assert_eq!(&fused_t[..n * bp], &plain_t[..], "back: {shape:?}");
                assert!(fused_t[n * bp..].iter().all(|x| x.is_nan()), "{shape:?}");
                for k in 0..n {
                    assert!(plain_t[k * bp + batch..(k + 1) * bp].iter().all(|&x| x == 0.0));
                }
                for b in 0..batch {
                    for k in 0..n {
                        assert_eq!(plain[b * n + k], t[k * bp + b]);
                    }
                }
            }
        }
    }

    #[test]
    fn layout_changes_round_trip_and_zero_the_padding() {
        let (batch, n) = (3, 2);
        let bp = padded(batch);
        assert_eq!(bp, 16);
        assert_eq!(padded(16), 16);
        assert_eq!(padded(17), 32);
        let rows = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0];
        let mut t = vec![9.0; n * bp];
        to_feature_major(&rows, batch, n, bp, &mut t);
        assert_eq!(&t[..4], &[1.0, 3.0, 5.0, 0.0]);
        assert_eq!(&t[bp..bp + 4], &[2.0, 4.0, 6.0, 0.0]);
        assert!(t[batch..bp].iter().all(|&x| x == 0.0));
        let mut back = [0.0; 6];
        to_batch_major(&t, batch, n, bp, &mut back);
        assert_eq!(back, rows);
    }
}
