//! The fused MLP kernel: the dense layers' forward and backward passes written for the DQN's shapes
//! (a batch of tens of rows, widths of a few to a few hundred) with AVX-512, chosen at run time.
//!
//! Why by hand: general GEMM kernels pack their operands and block for large matrices, and the `gemm`
//! crate on stable Rust runs its AVX2 kernels even on an AVX-512 CPU, so a 64 x 128 x 128 product
//! reached about a fifth of the core's FMA peak. Here the batch is the vector dimension: activations
//! are kept *feature-major* (`width x padded_batch`, the batch rounded up to 16 lanes, the padding
//! columns zero in every gradient), so that
//! - the forward pass `Z^T = W X^T + b` and the input gradient `dX^T = W^T dZ^T` broadcast one weight
//!   and multiply-add it into whole rows of the batch: a tile of 4 output rows x 64 columns is 16
//!   independent accumulators in registers, with bias, ReLU and the ReLU's backward mask fused into its
//!   load and store;
//! - the weight gradient `dW = dZ^T X` takes the layer's input batch-major (the observations as
//!   given, hidden layers transposed once in the backward pass) and vectorises along the input width,
//!   tiles of 4 rows x 64 inputs, masked loads and stores for widths that are not multiples of 16.
//!
//! Results differ from the generic path ([`crate::kernels::matmul`]) only in rounding (sums in another
//! order, fused multiply-adds); the tests pin the two together to 1e-5.
//!
//! Unsafe code: the crate denies it; this module is the one documented exception besides the
//! `gemm` call. Every `unsafe` block is one of two kinds: (1) an unaligned vector load or store
//! through a slice that the helper first cuts to the lanes touched, so the slice's bounds check
//! guarantees the memory, and (2) the call into a `#[target_feature(enable = "avx512f")]` function
//! from [`Avx512`]'s methods, whose only constructor checks the feature at run time. It is measured
//! (`robobo-lab bench agent`: the update with this kernel against the generic one in the same run) and
//! tested (`tests` below and the crate's candle comparisons, which run through this kernel on an
//! AVX-512 CPU).
#![expect(
    unsafe_code,
    reason = "AVX-512 loads/stores and target-feature calls; see the module documentation"
)]

use crate::aligned::Aligned;

/// Vector lanes of one AVX-512 register of `f32`.
pub(crate) const LANES: usize = 16;

/// Independent accumulators of [`Avx512::fma_chains`]: an FMA's latency (4 cycles on Skylake-SP) times
/// up to 2 units, with room to spare, in 16 of the 32 vector registers.
pub(crate) const FMA_CHAINS: usize = 16;

/// Runs `iterations` rounds of [`FMA_CHAINS`] independent 16-lane AVX-512 fused multiply-adds (no memory
/// traffic: the most FP32 work a core can do) and returns the FLOPs done (`iterations x 16 x 16 x 2`), or
/// `None` without AVX-512F. The caller times it: the rate is this core's measured FP32 ceiling, which the
/// fused kernel can be held to (the FMA units per core and the clock under AVX-512 load cannot be read
/// from the CPU; `robobo-lab bench agent` prints it).
pub fn fma_probe(iterations: usize) -> Option<f64> {
    let cpu = Avx512::detect()?;
    std::hint::black_box(cpu.fma_chains(std::hint::black_box(iterations)));
    Some((iterations * FMA_CHAINS * LANES * 2) as f64)
}

/// Runs the fused kernel's forward pass of one dense layer (`n_in` inputs, `n_out` outputs, ReLU, a batch
/// of `batch` columns) `iterations` times on fixed inputs that stay in cache, and returns the FLOPs done
/// (`iterations x 2 x n_in x n_out x batch`), or `None` without AVX-512F. The caller times it against
/// [`fma_probe`]: what the kernel reaches on data already in L1/L2, without the rest of an update.
pub fn dense_forward_probe(n_in: usize, n_out: usize, batch: usize, iterations: usize) -> Option<f64> {
    let cpu = Avx512::detect()?;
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

/// Proof that this CPU runs AVX-512F; the only way to reach the kernels. Built by [`Avx512::detect`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Avx512(());

impl Avx512 {
    /// `Some` when the CPU supports AVX-512F (checked once per call; std caches the CPUID result).
    pub fn detect() -> Option<Self> {
        #[cfg(target_arch = "x86_64")]
        if std::is_x86_feature_detected!("avx512f") {
            return Some(Self(()));
        }
        None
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
        #[cfg(target_arch = "x86_64")]
        // SAFETY: `self` exists only when AVX-512F was detected on this CPU.
        unsafe {
            x86::forward(w, bias, x_t, out_t, n_in, n_out, bp, relu)
        }
        #[cfg(not(target_arch = "x86_64"))]
        let _ = (w, bias, x_t, out_t, n_in, n_out, bp, relu);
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
        #[cfg(target_arch = "x86_64")]
        // SAFETY: `self` exists only when AVX-512F was detected on this CPU.
        unsafe {
            x86::input_gradient(w, dz_t, h_t, dx_t, n_in, n_out, bp)
        }
        #[cfg(not(target_arch = "x86_64"))]
        let _ = (w, dz_t, h_t, dx_t, n_in, n_out, bp);
    }

    /// `iterations` rounds of [`FMA_CHAINS`] independent 16-lane fused multiply-adds (`v = v * a + b`),
    /// the most FP32 work a core can do per cycle: enough chains to cover the instruction's latency on
    /// every FMA unit, no memory traffic. Returns the chains' sum (so that the work is not optimised away).
    pub fn fma_chains(self, iterations: usize) -> f32 {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: `self` exists only when AVX-512F was detected on this CPU.
        unsafe {
            x86::fma_chains(iterations)
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            let _ = iterations;
            0.0
        }
    }

    /// [`to_feature_major`] with AVX-512, a 16 x 16 block per register transpose.
    pub fn to_feature_major(self, rows: &[f32], batch: usize, n: usize, bp: usize, t: &mut [f32]) {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: `self` exists only when AVX-512F was detected on this CPU.
        unsafe {
            x86::to_feature_major(rows, batch, n, bp, t)
        }
        #[cfg(not(target_arch = "x86_64"))]
        let _ = (rows, batch, n, bp, t);
    }

    /// [`to_batch_major`] with AVX-512, a 16 x 16 block per register transpose.
    pub fn to_batch_major(self, t: &[f32], batch: usize, n: usize, bp: usize, rows: &mut [f32]) {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: `self` exists only when AVX-512F was detected on this CPU.
        unsafe {
            x86::to_batch_major(t, batch, n, bp, rows)
        }
        #[cfg(not(target_arch = "x86_64"))]
        let _ = (t, batch, n, bp, rows);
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
        #[cfg(target_arch = "x86_64")]
        // SAFETY: `self` exists only when AVX-512F was detected on this CPU.
        unsafe {
            x86::weight_gradient(dz_t, x, dw, db, n_in, n_out, batch, bp)
        }
        #[cfg(not(target_arch = "x86_64"))]
        let _ = (dz_t, x, dw, db, n_in, n_out, batch, bp);
    }
}

/// Batch-major `rows` (`batch x n`) into feature-major `t` (`n x bp`), the padding columns zeroed: the
/// plain loop that [`Avx512::to_feature_major`] is tested against.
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
/// [`Avx512::to_batch_major`] is tested against.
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
#[expect(
    clippy::needless_range_loop,
    reason = "a tile indexes its accumulators, operands and rows by the same row and vector"
)]
mod x86 {
    use std::arch::x86_64::{
        __m512, _CMP_GT_OQ, _mm512_add_ps, _mm512_cmp_ps_mask, _mm512_fmadd_ps, _mm512_loadu_ps,
        _mm512_mask_storeu_ps, _mm512_maskz_loadu_ps, _mm512_maskz_mov_ps, _mm512_max_ps,
        _mm512_reduce_add_ps, _mm512_set1_ps, _mm512_setzero_ps, _mm512_shuffle_f32x4, _mm512_shuffle_ps,
        _mm512_storeu_ps, _mm512_unpackhi_ps, _mm512_unpacklo_ps,
    };

    use super::LANES;

    /// See [`super::Avx512::fma_chains`].
    #[target_feature(enable = "avx512f")]
    pub(super) fn fma_chains(iterations: usize) -> f32 {
        let (a, b) = (_mm512_set1_ps(0.999_999), _mm512_set1_ps(1e-7));
        let mut chains = [_mm512_setzero_ps(); super::FMA_CHAINS];
        for _ in 0..iterations {
            for v in &mut chains {
                *v = _mm512_fmadd_ps(*v, a, b);
            }
        }
        chains.iter().map(|&v| _mm512_reduce_add_ps(v)).sum()
    }

    /// Loads the first 16 values of `s`.
    #[inline]
    #[target_feature(enable = "avx512f")]
    fn load(s: &[f32]) -> __m512 {
        let s = &s[..LANES];
        // SAFETY: `s` holds 16 readable `f32`.
        unsafe { _mm512_loadu_ps(s.as_ptr()) }
    }

    /// Stores `v` into the first 16 values of `s`.
    #[inline]
    #[target_feature(enable = "avx512f")]
    fn store(s: &mut [f32], v: __m512) {
        let s = &mut s[..LANES];
        // SAFETY: `s` holds 16 writable `f32`, borrowed uniquely.
        unsafe { _mm512_storeu_ps(s.as_mut_ptr(), v) }
    }

    /// Stores the first `n <= 16` lanes of `v` into `s`.
    #[inline]
    #[target_feature(enable = "avx512f")]
    fn store_first(s: &mut [f32], n: usize, v: __m512) {
        let s = &mut s[..n];
        // SAFETY: `s` holds `n` writable values; only lanes `0..n` are written.
        unsafe { _mm512_mask_storeu_ps(s.as_mut_ptr(), mask(n), v) }
    }

    /// The mask of lanes `0..n` (`n <= 16`).
    #[inline]
    fn mask(n: usize) -> u16 {
        if n >= LANES { u16::MAX } else { (1u16 << n) - 1 }
    }

    /// Calls `$tile::<R, N>($args)` for the runtime `(r, n)`, each in `1..=4`.
    macro_rules! tile {
        ($tile:ident, $r:expr, $n:expr, ($($arg:expr),*)) => {
            match ($r, $n) {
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

    /// The 16 x 16 transpose of `r` (row `i` lane `j` becomes row `j` lane `i`) in 64 shuffles: pairs
    /// of rows interleaved, then fours, within each 128-bit lane, then the 128-bit lanes regrouped.
    #[inline]
    #[target_feature(enable = "avx512f")]
    fn transpose16(r: &[__m512; LANES]) -> [__m512; LANES] {
        let mut t = [_mm512_setzero_ps(); LANES];
        for i in (0..LANES).step_by(2) {
            t[i] = _mm512_unpacklo_ps(r[i], r[i + 1]);
            t[i + 1] = _mm512_unpackhi_ps(r[i], r[i + 1]);
        }
        // u[4g + q], lane L: column 4L + q of rows 4g..4g + 4.
        let mut u = [_mm512_setzero_ps(); LANES];
        for g in (0..LANES).step_by(4) {
            u[g] = _mm512_shuffle_ps::<0x44>(t[g], t[g + 2]);
            u[g + 1] = _mm512_shuffle_ps::<0xEE>(t[g], t[g + 2]);
            u[g + 2] = _mm512_shuffle_ps::<0x44>(t[g + 1], t[g + 3]);
            u[g + 3] = _mm512_shuffle_ps::<0xEE>(t[g + 1], t[g + 3]);
        }
        let mut c = [_mm512_setzero_ps(); LANES];
        for q in 0..4 {
            let (a, b, cc, d) = (u[q], u[4 + q], u[8 + q], u[12 + q]);
            let v0 = _mm512_shuffle_f32x4::<0x88>(a, b);
            let v1 = _mm512_shuffle_f32x4::<0xDD>(a, b);
            let w0 = _mm512_shuffle_f32x4::<0x88>(cc, d);
            let w1 = _mm512_shuffle_f32x4::<0xDD>(cc, d);
            c[q] = _mm512_shuffle_f32x4::<0x88>(v0, w0);
            c[8 + q] = _mm512_shuffle_f32x4::<0xDD>(v0, w0);
            c[4 + q] = _mm512_shuffle_f32x4::<0x88>(v1, w1);
            c[12 + q] = _mm512_shuffle_f32x4::<0xDD>(v1, w1);
        }
        c
    }

    /// Feature-major `t` (`n x bp`) into batch-major `rows` (`batch x n`), one 16 x 16 block at a time
    /// through registers ([`transpose16`]; gathers, one column per instruction, took 3.6 cycles per
    /// value here): the block's rows past `n` read as zero, and only its rows below `batch` and lanes
    /// below `n` are stored.
    #[target_feature(enable = "avx512f")]
    pub(super) fn to_batch_major(t: &[f32], batch: usize, n: usize, bp: usize, rows: &mut [f32]) {
        let batch = batch.min(bp);
        for k0 in (0..n).step_by(LANES) {
            let lanes = (n - k0).min(LANES);
            for b0 in (0..batch).step_by(LANES) {
                let mut block = [_mm512_setzero_ps(); LANES];
                if lanes == LANES && batch - b0 >= LANES {
                    // A whole block: its 16 rows and 16 columns bounds-checked once each.
                    let src = &t[k0 * bp + b0..(k0 + LANES - 1) * bp + b0 + LANES];
                    for (i, v) in block.iter_mut().enumerate() {
                        // SAFETY: reads `src[i * bp..i * bp + 16]`, inside `src` (`i <= 15`).
                        *v = unsafe { _mm512_loadu_ps(src.as_ptr().add(i * bp)) };
                    }
                    let dst = &mut rows[b0 * n + k0..(b0 + LANES - 1) * n + k0 + LANES];
                    for (j, &v) in transpose16(&block).iter().enumerate() {
                        // SAFETY: writes `dst[j * n..j * n + 16]`, inside `dst` (`j <= 15`), borrowed
                        // uniquely.
                        unsafe { _mm512_storeu_ps(dst.as_mut_ptr().add(j * n), v) };
                    }
                    continue;
                }
                for (i, v) in block.iter_mut().enumerate().take(lanes) {
                    *v = load(&t[(k0 + i) * bp + b0..]);
                }
                let columns = transpose16(&block);
                for (j, &v) in columns.iter().enumerate().take(batch - b0) {
                    store_first(&mut rows[(b0 + j) * n + k0..], lanes, v);
                }
            }
        }
    }

    /// Batch-major `rows` (`batch x n`) into feature-major `t` (`n x bp`), a 16 x 16 block at a time
    /// through registers ([`transpose16`]): the block's rows past `batch` read as zero, so the padding
    /// columns come out zero.
    #[target_feature(enable = "avx512f")]
    pub(super) fn to_feature_major(rows: &[f32], batch: usize, n: usize, bp: usize, t: &mut [f32]) {
        let batch = batch.min(bp);
        for k0 in (0..n).step_by(LANES) {
            let lanes = (n - k0).min(LANES);
            for b0 in (0..bp).step_by(LANES) {
                let mut block = [_mm512_setzero_ps(); LANES];
                for (j, v) in block.iter_mut().enumerate().take(batch.saturating_sub(b0)) {
                    let row = &rows[(b0 + j) * n + k0..(b0 + j) * n + k0 + lanes];
                    // SAFETY: lanes `0..lanes` read `row`, whose bounds were just checked; the others
                    // are masked off.
                    *v = unsafe { _mm512_maskz_loadu_ps(mask(lanes), row.as_ptr()) };
                }
                for (i, &v) in transpose16(&block).iter().enumerate().take(lanes) {
                    store(&mut t[(k0 + i) * bp + b0..], v);
                }
            }
        }
    }

    /// Rows per tile and vectors per tile: 4 x 4 = 16 accumulators, 4 vector loads and 4 broadcasts
    /// per 16 multiply-adds (two FMA units at latency 4 need 8 chains in flight).
    const ROWS: usize = 4;
    const VECS: usize = 4;

    #[allow(clippy::too_many_arguments, reason = "one dense layer's operands and shape")]
    #[target_feature(enable = "avx512f")]
    pub(super) fn forward(
        w: &[f32],
        bias: &[f32],
        x_t: &[f32],
        out_t: &mut [f32],
        n_in: usize,
        n_out: usize,
        bp: usize,
        relu: bool,
    ) {
        let mut o = 0;
        while o < n_out {
            let r = (n_out - o).min(ROWS);
            let mut c = 0;
            while c < bp {
                let n = ((bp - c) / LANES).min(VECS);
                tile!(forward_tile, r, n, (w, bias, x_t, out_t, n_in, bp, o, c, relu));
                c += n * LANES;
            }
            o += r;
        }
    }

    #[allow(clippy::too_many_arguments, reason = "one tile's operands and place")]
    #[inline]
    #[target_feature(enable = "avx512f")]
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
        let mut acc = [[_mm512_setzero_ps(); N]; R];
        let mut rows: [&[f32]; R] = [&[]; R];
        for r in 0..R {
            rows[r] = &w[(o + r) * n_in..(o + r + 1) * n_in];
            let b = _mm512_set1_ps(bias[o + r]);
            acc[r] = [b; N];
        }
        if n_in > 0 {
            // Bounds checked once for the whole tile; the loop reads inside this slice and `rows` only.
            let x_tile = &x_t[c..(n_in - 1) * bp + c + N * LANES];
            for k in 0..n_in {
                let mut xv = [_mm512_setzero_ps(); N];
                for v in 0..N {
                    // SAFETY: reads `x_tile[k * bp + v * 16..][..16]`, below `(n_in - 1) * bp + N * 16
                    // = x_tile.len()` (`k < n_in`, `v < N`).
                    xv[v] = unsafe { _mm512_loadu_ps(x_tile.as_ptr().add(k * bp + v * LANES)) };
                }
                for r in 0..R {
                    // SAFETY: `rows[r]` holds `n_in` weights and `k < n_in`.
                    let s = _mm512_set1_ps(unsafe { *rows[r].as_ptr().add(k) });
                    for v in 0..N {
                        acc[r][v] = _mm512_fmadd_ps(s, xv[v], acc[r][v]);
                    }
                }
            }
        }
        let zero = _mm512_setzero_ps();
        for r in 0..R {
            let out = &mut out_t[(o + r) * bp + c..(o + r) * bp + c + N * LANES];
            for v in 0..N {
                let z = if relu {
                    _mm512_max_ps(acc[r][v], zero)
                } else {
                    acc[r][v]
                };
                store(&mut out[v * LANES..], z);
            }
        }
    }

    #[allow(clippy::too_many_arguments, reason = "one dense layer's operands and shape")]
    #[target_feature(enable = "avx512f")]
    pub(super) fn input_gradient(
        w: &[f32],
        dz_t: &[f32],
        h_t: Option<&[f32]>,
        dx_t: &mut [f32],
        n_in: usize,
        n_out: usize,
        bp: usize,
    ) {
        let mut k = 0;
        while k < n_in {
            let r = (n_in - k).min(ROWS);
            let mut c = 0;
            while c < bp {
                let n = ((bp - c) / LANES).min(VECS);
                tile!(
                    input_gradient_tile,
                    r,
                    n,
                    (w, dz_t, h_t, dx_t, n_in, n_out, bp, k, c)
                );
                c += n * LANES;
            }
            k += r;
        }
    }

    #[allow(clippy::too_many_arguments, reason = "one tile's operands and place")]
    #[inline]
    #[target_feature(enable = "avx512f")]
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
        let mut acc = [[_mm512_setzero_ps(); N]; R];
        if n_out > 0 {
            // Bounds checked once for the whole tile; the loop reads inside these two slices only.
            let dz_tile = &dz_t[c..(n_out - 1) * bp + c + N * LANES];
            let w_tile = &w[k..(n_out - 1) * n_in + k + R];
            for o in 0..n_out {
                let mut dv = [_mm512_setzero_ps(); N];
                for v in 0..N {
                    // SAFETY: reads `dz_tile[o * bp + v * 16..][..16]`, below `(n_out - 1) * bp + N * 16
                    // = dz_tile.len()` (`o < n_out`, `v < N`).
                    dv[v] = unsafe { _mm512_loadu_ps(dz_tile.as_ptr().add(o * bp + v * LANES)) };
                }
                for r in 0..R {
                    // SAFETY: `o * n_in + r < (n_out - 1) * n_in + R = w_tile.len()`.
                    let s = _mm512_set1_ps(unsafe { *w_tile.as_ptr().add(o * n_in + r) });
                    for v in 0..N {
                        acc[r][v] = _mm512_fmadd_ps(s, dv[v], acc[r][v]);
                    }
                }
            }
        }
        let zero = _mm512_setzero_ps();
        for r in 0..R {
            let at = (k + r) * bp + c;
            let out = &mut dx_t[at..at + N * LANES];
            for v in 0..N {
                let g = match h_t {
                    // The ReLU's backward: keep the gradient where its output was positive.
                    Some(h) => {
                        let h = load(&h[at + v * LANES..]);
                        _mm512_maskz_mov_ps(_mm512_cmp_ps_mask::<_CMP_GT_OQ>(h, zero), acc[r][v])
                    }
                    None => acc[r][v],
                };
                store(&mut out[v * LANES..], g);
            }
        }
    }

    #[allow(clippy::too_many_arguments, reason = "one dense layer's operands and shape")]
    #[target_feature(enable = "avx512f")]
    pub(super) fn weight_gradient(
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
                tile!(weight_gradient_tile, r, n, (dz_t, x, dw, n_in, batch, bp, o, k));
                k += n * LANES;
            }
            o += r;
        }
        // The bias gradient: each row of dZ^T summed (its padding columns are zero).
        for (o, g) in db[..n_out].iter_mut().enumerate() {
            let row = &dz_t[o * bp..(o + 1) * bp];
            let mut sum = _mm512_setzero_ps();
            for v in 0..bp / LANES {
                sum = _mm512_add_ps(sum, load(&row[v * LANES..]));
            }
            *g = _mm512_reduce_add_ps(sum);
        }
    }

    #[allow(clippy::too_many_arguments, reason = "one tile's operands and place")]
    #[inline]
    #[target_feature(enable = "avx512f")]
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
        // The tile's columns `k..k + width` of every input row, in vectors of which only the last
        // may be partial (the caller makes `N = ceil(width / 16)`).
        let width = (n_in - k).min(N * LANES);
        let mut masks = [u16::MAX; N];
        let mut lanes = [LANES; N];
        for v in 0..N {
            lanes[v] = (width - v * LANES).min(LANES);
            masks[v] = mask(lanes[v]);
        }
        if batch == 0 {
            return;
        }
        // Bounds checked once for the whole tile; the loop below reads inside these two slices only.
        let x_tile = &x[k..(batch - 1) * n_in + k + width];
        let dz_tile = &dz_t[o * bp..(o + R - 1) * bp + batch];
        let mut acc = [[_mm512_setzero_ps(); N]; R];
        for b in 0..batch {
            let mut xv = [_mm512_setzero_ps(); N];
            for v in 0..N {
                // SAFETY: the enabled lanes are `b * n_in + v * 16 + (0..lanes[v])`, all below
                // `b * n_in + width <= x_tile.len()` (`b < batch`); the offset itself is inside too.
                xv[v] = unsafe { _mm512_maskz_loadu_ps(masks[v], x_tile.as_ptr().add(b * n_in + v * LANES)) };
            }
            for r in 0..R {
                // SAFETY: `r * bp + b < (R - 1) * bp + batch = dz_tile.len()`.
                let s = _mm512_set1_ps(unsafe { *dz_tile.as_ptr().add(r * bp + b) });
                for v in 0..N {
                    acc[r][v] = _mm512_fmadd_ps(s, xv[v], acc[r][v]);
                }
            }
        }
        for r in 0..R {
            let at = (o + r) * n_in + k;
            let out = &mut dw[at..at + width];
            for v in 0..N {
                store_first(&mut out[v * LANES..], lanes[v], acc[r][v]);
            }
        }
    }
}

/// The feature-major buffers of one batch for the fused kernel, beside [`crate::network::Activations`]'
/// batch-major `layers` (whose first entry is the input and last the output, as in the generic path;
/// the hidden entries are filled by the backward pass, which needs them for the weight gradients).
#[derive(Debug, Clone)]
pub(crate) struct FusedActs {
    cpu: Avx512,
    /// The batch rounded up to whole vectors.
    bp: usize,
    /// `t[l]`: dense layer `l`'s input, `sizes[l] x bp` (`t[0]` the observations); the last the output.
    t: Vec<Aligned>,
    /// Back-propagated gradients, `width x bp`, two buffers swapped layer by layer.
    grad_a: Aligned,
    grad_b: Aligned,
}

impl FusedActs {
    /// Buffers for `batch` rows of an MLP with dense widths `sizes`.
    pub fn new(cpu: Avx512, sizes: &[usize], batch: usize) -> Self {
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
        arch: &crate::network::Architecture,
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
        arch: &crate::network::Architecture,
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
    use crate::network::{Activations, Architecture, Kernel, backward, forward};

    /// The fused kernel against the generic one (gemm, the path the candle comparisons pinned first)
    /// on fixed random weights and inputs: outputs and every parameter gradient within 1e-5, for
    /// shapes that exercise every tile remainder (batches not a multiple of 16, widths not a multiple
    /// of 4 or 16, one hidden layer or three).
    #[test]
    fn the_fma_probe_computes_its_chains_and_counts_its_flops() {
        let Some(cpu) = Avx512::detect() else {
            assert_eq!(fma_probe(10), None);
            return;
        };
        // v <- 0.999999 v + 1e-7 from 0, 1000 times: 1e-7 (1 - a^1000) / (1 - a) in every lane and chain.
        let a = 0.999_999_f64;
        let lane = 1e-7 * (1.0 - a.powi(1000)) / (1.0 - a);
        let expected = lane * (FMA_CHAINS * LANES) as f64;
        let got = f64::from(cpu.fma_chains(1000));
        assert!(
            (got - expected).abs() < 1e-4 * expected,
            "{got} against {expected}"
        );
        assert_eq!(fma_probe(10), Some(10.0 * 16.0 * 16.0 * 2.0));
    }

    #[test]
    fn the_dense_forward_probe_counts_the_flops_of_its_batch() {
        if Avx512::detect().is_none() {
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

    #[test]
    fn fused_forward_and_backward_match_the_generic_kernel() {
        if Avx512::detect().is_none() {
            // Nothing to compare on this CPU: every network runs the generic kernel.
            assert_eq!(Kernel::best(&Architecture::new(3, &[8], 2)), Kernel::Generic);
            return;
        }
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
            let mut fused = Activations::with_kernel(&arch, batch, Kernel::FusedAvx512);
            let mut generic = Activations::with_kernel(&arch, batch, Kernel::Generic);
            assert_eq!(fused.kernel(), Kernel::FusedAvx512);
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
            let shape = (obs, &hidden, actions, batch);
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

    #[test]
    fn the_register_transposes_move_every_value_as_the_plain_loops_do() {
        let Some(cpu) = Avx512::detect() else {
            return;
        };
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        // Whole blocks, partial widths and batches on either side of 16, and one value.
        for (batch, n) in [(64, 128), (1, 1), (15, 14), (16, 16), (17, 33), (40, 5), (64, 7)] {
            let bp = padded(batch);
            let t: Vec<f32> = (0..n * bp).map(|_| rng.random_range(-1.0..1.0)).collect();
            let mut plain = vec![f32::NAN; batch * n];
            let mut fused = vec![f32::NAN; batch * n + 3];
            to_batch_major(&t, batch, n, bp, &mut plain);
            cpu.to_batch_major(&t, batch, n, bp, &mut fused);
            assert_eq!(&fused[..batch * n], &plain[..], "batch {batch}, width {n}");
            // Nothing past the output is written.
            assert!(fused[batch * n..].iter().all(|x| x.is_nan()));
            // And back, the padding columns zeroed.
            let mut plain_t = vec![f32::NAN; n * bp];
            let mut fused_t = vec![f32::NAN; n * bp + 3];
            to_feature_major(&plain, batch, n, bp, &mut plain_t);
            cpu.to_feature_major(&plain, batch, n, bp, &mut fused_t);
            assert_eq!(&fused_t[..n * bp], &plain_t[..], "back: batch {batch}, width {n}");
            assert!(fused_t[n * bp..].iter().all(|x| x.is_nan()));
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
