//! `robobo-lab bench agent`: the DQN's gradient updates per second (batch 64, the paper's 128x128
//! network) and microseconds per action choice, each the median of several runs, measured side by
//! side with the straightforward candle loop in the same process.
//!
//! The figures, in the order of the measures that make the fast path:
//! - `candle_loop`: candle's tensor API as a researcher writes it (forward, `huber`, `backward`, a
//!   clip over the `GradStore`, `AdamW::step`). candle's matrix products use rayon's pool unless
//!   `RAYON_NUM_THREADS=1`; `candle_loop threads_on_cpu` is how many of the process's threads ran
//!   on a CPU during those updates (measured from Linux's per-thread run times; left out where the
//!   kernel does not report them).
//! - `candle_host_adam`: the same, with Adam fused into one host loop per tensor.
//! - `fused_step`: the agent's own step with the fastest kernel for this CPU (`agent::Kernel`; the
//!   fused MLP kernel on AVX-512F, else on AVX2 with FMA), hand-written back-propagation, clip and
//!   Adam as single loops; `generic_kernel_step` the same step on candle's `gemm` kernel called
//!   directly into reused buffers (the path before the fused kernel), measured alternately with it.
//! - `gflops` and `of_peak`: [`Dqn::update_flops`] (the dense layers' products, 9.40 MFLOP per
//!   update here) times updates per second, and its fraction of one core's FP32 peak (`Peak`:
//!   detected SIMD width and FMA, an assumed 2 FMA units, the nominal clock); `cpu_fp32_measured_peak`
//!   and `of_measured_peak`: the same against the core's measured throughput in a loop of independent
//!   fused multiply-adds on the fused kernel's vectors ([`agent::fma_probe`]: AVX-512, else AVX2), both
//!   on-CPU, the median over rounds of the fraction within a round (the updates, then the probe for
//!   about as long), which shows how many FMA units and what clock the core really gives under vector
//!   load. `fused_forward_128x128 of_measured_peak`: the hidden layer's forward kernel alone on data
//!   that stays in cache
//!   ([`agent::dense_forward_probe`]), timed after the probe in each round: the kernel's own ceiling,
//!   which bounds what the update can reach.
//! - acting: candle forward + argmax; the agent's kernel forward on a batch of one; the agent's plain
//!   forward from the flat weights (what `act_greedy` uses); a batched choice for 16 observations.
//! - `cnn_4x64x64`: seed 001's convolutional Q-network (`scenarios/agents/seed001/cnn.ron`'s layers)
//!   on 4 stacked 64 x 64 frames, batch 32: `candle` is candle's `Conv2d` + autograd + `AdamW`
//!   ([`CandleReference`]), `fused` the agent's own step (im2col + the single-threaded kernel,
//!   hand-written backward); updates per second and microseconds per greedy action of each.
//! - `cnn_lstm256_4x64x64`: the same convolutions on each frame alone, then an LSTM of 256 over the
//!   four frames (`agents/seed001/cnn_lstm.ron`), the agent's own step.

use std::time::Instant;

use agent::{Batch, CandleReference, Dqn, DqnConfig, Kernel};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::{Figure, median_result};
use crate::Result;

/// Observation length of the benchmark network (the push-home task's inputs) and its actions.
const OBSERVATION_LEN: usize = 14;
const NUM_ACTIONS: usize = 5;
const BATCH: usize = 64;

fn random_batch(rng: &mut ChaCha8Rng) -> Batch {
    let n = BATCH * OBSERVATION_LEN;
    Batch {
        observations: (0..n).map(|_| rng.random_range(-1.0..1.0)).collect(),
        next_observations: (0..n).map(|_| rng.random_range(-1.0..1.0)).collect(),
        actions: (0..BATCH)
            .map(|_| rng.random_range(0..NUM_ACTIONS as u32))
            .collect(),
        rewards: (0..BATCH).map(|_| rng.random_range(-1.0..1.0)).collect(),
        terminated: (0..BATCH).map(|_| rng.random_bool(0.05)).collect(),
    }
}

/// Updates per second of `update` over `count` calls cycling through `batches`.
fn updates_per_s(
    count: usize,
    batches: &[Batch],
    mut update: impl FnMut(&Batch) -> Result<f32>,
) -> Result<f64> {
    let mut sink = 0.0f32;
    let start = Instant::now();
    for i in 0..count {
        sink += update(&batches[i % batches.len()])?;
    }
    let elapsed = start.elapsed().as_secs_f64();
    std::hint::black_box(sink);
    Ok(count as f64 / elapsed)
}

/// `amount` per second of this thread's on-CPU time since `before` ([`super::thread_cpu_ns`]), if known.
fn per_cpu_second(amount: f64, before: Option<u64>) -> Option<f64> {
    let elapsed = before.zip(super::thread_cpu_ns())?;
    let seconds = elapsed.1.saturating_sub(elapsed.0) as f64 / 1e9;
    (seconds > 0.0).then(|| amount / seconds)
}

/// Microseconds per call of `act` over `count` calls cycling through `observations`.
fn micros_per_action(
    count: usize,
    observations: &[Vec<f32>],
    mut act: impl FnMut(&[f32]) -> Result<usize>,
) -> Result<f64> {
    let mut sink = 0usize;
    let start = Instant::now();
    for i in 0..count {
        sink += act(&observations[i % observations.len()])?;
    }
    let elapsed = start.elapsed().as_secs_f64();
    std::hint::black_box(sink);
    Ok(elapsed * 1e6 / count as f64)
}

/// Measures the agent figures, each the median of `runs` runs.
pub fn run(runs: usize) -> Result<Vec<Figure>> {
    let config = DqnConfig {
        batch_size: BATCH,
        ..DqnConfig::default()
    };
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let batches: Vec<Batch> = (0..16).map(|_| random_batch(&mut rng)).collect();
    let observations: Vec<Vec<f32>> = (0..64)
        .map(|_| {
            (0..OBSERVATION_LEN)
                .map(|_| rng.random_range(-1.0..1.0))
                .collect()
        })
        .collect();
    let flat: Vec<f32> = observations[..16].concat();

    let mut fused = Dqn::new(OBSERVATION_LEN, NUM_ACTIONS, &config, 1)?;
    let mut candle = CandleReference::from_dqn(&fused)?;
    let mut candle_host_adam = CandleReference::from_dqn(&fused)?.with_host_adam();

    let (candle_ups, candle_threads) = super::threads_on_cpu(|| {
        median_result(runs, || updates_per_s(300, &batches, |b| Ok(candle.update(b)?)))
    });
    let candle_ups = candle_ups?;
    let host_adam_ups = median_result(runs, || {
        updates_per_s(300, &batches, |b| Ok(candle_host_adam.update(b)?))
    })?;
    // The agent's step with the best kernel for this CPU, and with the generic (gemm) kernel it used
    // before the fused one, measured alternately so that load on the machine hits both alike.
    let best_kernel = fused.kernel();
    let mut generic = Dqn::new(OBSERVATION_LEN, NUM_ACTIONS, &config, 1)?;
    generic.set_kernel(Kernel::Generic)?;
    let (mut fused_runs, mut generic_runs) = (Vec::new(), Vec::new());
    updates_per_s(200, &batches, |b| Ok(fused.train_on_batch(b)?))?;
    updates_per_s(200, &batches, |b| Ok(generic.train_on_batch(b)?))?;
    // The core's measured FMA throughput, in rounds with the updates: each round times 500 fused updates
    // and then the probe for about as long (a tenth of a second each), both on-CPU (on a shared core, wall
    // time counts other processes' turns), and the fraction is the median of the rounds' own fractions.
    // This machine's core gave the probe anything from 85 to 128 GFLOP/s within minutes (presumably as a
    // host's other guests share the physical core); a drift slower than a round cancels in its fraction,
    // where a median of updates over a median of probes, taken apart, would not.
    let flops = fused.update_flops(BATCH);
    let (mut peak_runs, mut fused_cpu_runs, mut fractions) = (Vec::new(), Vec::new(), Vec::new());
    let mut layer_fractions = Vec::new();
    for _ in 0..4 * runs.max(1) {
        let before = super::thread_cpu_ns();
        fused_runs.push(updates_per_s(500, &batches, |b| Ok(fused.train_on_batch(b)?))?);
        let fused_cpu = per_cpu_second(500.0, before);
        let before = super::thread_cpu_ns();
        let peak = agent::fma_probe(20_000_000).and_then(|probe| per_cpu_second(probe / 1e9, before));
        if let (Some(fused_cpu), Some(peak)) = (fused_cpu, peak) {
            fused_cpu_runs.push(fused_cpu);
            peak_runs.push(peak);
            fractions.push(flops * fused_cpu / 1e9 / peak);
            // The hidden layer's forward kernel alone (128 x 128, the batch), on data that stays in cache,
            // against the same round's probe: what the kernel reaches without the rest of an update.
            let before = super::thread_cpu_ns();
            let layer = agent::dense_forward_probe(128, 128, BATCH, 2_500)
                .and_then(|done| per_cpu_second(done / 1e9, before));
            if let Some(layer) = layer {
                layer_fractions.push(layer / peak);
            }
        }
        generic_runs.push(updates_per_s(250, &batches, |b| Ok(generic.train_on_batch(b)?))?);
    }
    let (fused_ups, generic_ups) = (super::median(&fused_runs), super::median(&generic_runs));
    // The three are pushed together, in rounds where both on-CPU times were known.
    let measured = (!fractions.is_empty()).then(|| {
        (
            super::median(&peak_runs),
            super::median(&fused_cpu_runs),
            super::median(&fractions),
        )
    });
    let peak = Peak::of_this_cpu();

    let candle_act = median_result(runs, || {
        micros_per_action(3000, &observations, |o| Ok(candle.act_greedy(o)?))
    })?;
    let mut one = [0usize; 1];
    let kernel_act = median_result(runs, || {
        micros_per_action(20_000, &observations, |o| {
            fused.act_greedy_batch(o, &mut one)?;
            Ok(one[0])
        })
    })?;
    let plain_act = median_result(runs, || {
        micros_per_action(50_000, &observations, |o| Ok(fused.act_greedy(o)?))
    })?;
    let mut sixteen = [0usize; 16];
    let batched_act = median_result(runs, || {
        let calls = 5_000;
        let start = Instant::now();
        for _ in 0..calls {
            fused.act_greedy_batch(&flat, &mut sixteen)?;
        }
        Ok(start.elapsed().as_secs_f64() * 1e6 / (calls * 16) as f64)
    })?;

    // Seed 001's pixel CNN (scenarios/agents/seed001/cnn.ron's layers): 4 x 64 x 64 frames, batch 32.
    let cnn = cnn_figures(runs, &mut rng)?;

    let mut figures = Vec::new();
    if let Some(threads) = candle_threads {
        figures.push(Figure::new(
            "agent candle_loop threads_on_cpu",
            threads as f64,
            "threads",
        ));
    }
    figures.extend([
        Figure::new("agent candle_loop updates_per_s", candle_ups, "updates/s"),
        Figure::new("agent candle_host_adam updates_per_s", host_adam_ups, "updates/s"),
        Figure::new("agent fused_step updates_per_s", fused_ups, "updates/s"),
        Figure::new("agent fused_vs_candle speedup", fused_ups / candle_ups, "x"),
        Figure::new(
            "agent generic_kernel_step updates_per_s",
            generic_ups,
            "updates/s",
        ),
        Figure::new(
            format!("agent fused_step kernel_{best_kernel:?}_vs_generic speedup"),
            fused_ups / generic_ups,
            "x",
        ),
        Figure::new("agent update flops", flops / 1e6, "MFLOP"),
        Figure::new("agent candle_loop gflops", flops * candle_ups / 1e9, "GFLOP/s"),
        Figure::new(
            "agent generic_kernel_step gflops",
            flops * generic_ups / 1e9,
            "GFLOP/s",
        ),
        Figure::new("agent fused_step gflops", flops * fused_ups / 1e9, "GFLOP/s"),
        Figure::new(
            format!(
                "agent cpu_fp32_peak ({} lanes x 2 FLOP x {} FMA units x {:.2} GHz {})",
                peak.lanes, peak.fma_units, peak.ghz, peak.ghz_source
            ),
            peak.gflops(),
            "GFLOP/s",
        ),
        Figure::new(
            "agent candle_loop of_peak",
            100.0 * flops * candle_ups / 1e9 / peak.gflops(),
            "%",
        ),
        Figure::new(
            "agent generic_kernel_step of_peak",
            100.0 * flops * generic_ups / 1e9 / peak.gflops(),
            "%",
        ),
        Figure::new(
            "agent fused_step of_peak",
            100.0 * flops * fused_ups / 1e9 / peak.gflops(),
            "%",
        ),
    ]);
    if let (Some((measured, fused_cpu_ups, fraction)), Some(probe)) = (measured, agent::fma_probe_shape()) {
        figures.extend([
            Figure::new(
                format!(
                    "agent cpu_fp32_measured_peak (FMA loop, {} chains of {} lanes, on-CPU)",
                    probe.chains, probe.lanes
                ),
                measured,
                "GFLOP/s",
            ),
            Figure::new(
                "agent fused_step on_cpu_gflops",
                flops * fused_cpu_ups / 1e9,
                "GFLOP/s",
            ),
            Figure::new(
                "agent fused_step of_measured_peak (on-CPU, median of rounds)",
                100.0 * fraction,
                "%",
            ),
        ]);
    }
    if !layer_fractions.is_empty() {
        figures.push(Figure::new(
            "agent fused_forward_128x128 of_measured_peak (one layer, in cache, on-CPU, median of rounds)",
            100.0 * super::median(&layer_fractions),
            "%",
        ));
    }
    figures.extend([
        Figure::new("agent candle act_us", candle_act, "us/action"),
        Figure::new("agent kernel_batch_of_one act_us", kernel_act, "us/action"),
        Figure::new("agent plain_forward act_us", plain_act, "us/action"),
        Figure::new("agent batched_16 act_us", batched_act, "us/action"),
        Figure::new("agent plain_vs_candle act speedup", candle_act / plain_act, "x"),
        Figure::new(
            "agent cnn_4x64x64 candle updates_per_s",
            cnn.candle_ups,
            "updates/s",
        ),
        Figure::new(
            "agent cnn_4x64x64 fused updates_per_s",
            cnn.fused_ups,
            "updates/s",
        ),
        Figure::new(
            "agent cnn_4x64x64 fused_vs_candle speedup",
            cnn.fused_ups / cnn.candle_ups,
            "x",
        ),
        Figure::new("agent cnn_4x64x64 candle act_us", cnn.candle_act, "us/action"),
        Figure::new("agent cnn_4x64x64 fused act_us", cnn.fused_act, "us/action"),
        Figure::new(
            "agent cnn_lstm256_4x64x64 fused updates_per_s",
            cnn.lstm_ups,
            "updates/s",
        ),
        Figure::new(
            "agent cnn_lstm256_4x64x64 fused act_us",
            cnn.lstm_act,
            "us/action",
        ),
    ]);
    Ok(figures)
}

/// One core's FP32 peak: `lanes x 2 (a fused multiply-add) x fma_units x ghz` GFLOP/s.
///
/// The SIMD width and FMA are detected at run time (AVX-512F: 16 lanes, AVX2 with FMA: 8, else 4
/// lanes and no FMA, counted as 1 FLOP per lane and unit). The FMA units per core cannot be
/// detected: assumed 2, true of the AVX-512 Xeons of the Skylake-SP and later server lines this
/// project runs on (Gold 6xxx, Platinum; some Silver and Gold 5xxx parts have one 512-bit unit,
/// which doubles every fraction of peak printed). The clock is the nominal one in `/proc/cpuinfo`'s
/// model name (`@ 2.00GHz`), else its `cpu MHz`, else 2 GHz; heavy AVX-512 code may run below it.
struct Peak {
    lanes: usize,
    flops_per_lane: f64,
    fma_units: usize,
    ghz: f64,
    ghz_source: &'static str,
}

impl Peak {
    fn of_this_cpu() -> Self {
        #[cfg(target_arch = "x86_64")]
        let (lanes, fma) = if std::is_x86_feature_detected!("avx512f") {
            (16, true)
        } else if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
            (8, true)
        } else {
            (4, std::is_x86_feature_detected!("fma"))
        };
        #[cfg(not(target_arch = "x86_64"))]
        let (lanes, fma) = (4, true);
        let (ghz, ghz_source) = nominal_ghz();
        Self {
            lanes,
            flops_per_lane: if fma { 2.0 } else { 1.0 },
            fma_units: 2,
            ghz,
            ghz_source,
        }
    }

    fn gflops(&self) -> f64 {
        self.lanes as f64 * self.flops_per_lane * self.fma_units as f64 * self.ghz
    }
}

/// The nominal clock in GHz and where it was read.
fn nominal_ghz() -> (f64, &'static str) {
    let cpuinfo = std::fs::read_to_string("/proc/cpuinfo").unwrap_or_default();
    parse_nominal_ghz(&cpuinfo)
}

fn parse_nominal_ghz(cpuinfo: &str) -> (f64, &'static str) {
    let field = |name: &str| {
        cpuinfo
            .lines()
            .find(|l| l.starts_with(name))
            .and_then(|l| l.split_once(':'))
            .map(|(_, v)| v.trim().to_string())
    };
    if let Some(ghz) = field("model name")
        .and_then(|m| m.rsplit_once('@').map(|(_, f)| f.trim().to_string()))
        .and_then(|f| f.strip_suffix("GHz").and_then(|g| g.trim().parse::<f64>().ok()))
    {
        return (ghz, "nominal, model name");
    }
    if let Some(mhz) = field("cpu MHz").and_then(|m| m.parse::<f64>().ok()) {
        return (mhz / 1000.0, "cpu MHz");
    }
    (2.0, "assumed")
}

/// The convolutional network's figures, candle's and the agent's own.
struct CnnFigures {
    /// The same network with the LSTM of 256 over the frames (`agents/seed001/cnn_lstm.ron`).
    lstm_ups: f64,
    lstm_act: f64,
    candle_ups: f64,
    fused_ups: f64,
    candle_act: f64,
    fused_act: f64,
}

/// Updates per second (batch 32) and microseconds per greedy action of the convolutional Q-network on
/// 4 stacked 64 x 64 frames, 5 actions, candle's way and the agent's.
fn cnn_figures(runs: usize, rng: &mut ChaCha8Rng) -> Result<CnnFigures> {
    const FRAME_LEN: usize = 4 * 64 * 64;
    const CNN_BATCH: usize = 32;
    let layer = |channels| agent::ConvLayer {
        channels,
        kernel: 5,
        stride: 2,
    };
    let config = DqnConfig {
        conv_layers: vec![layer(16), layer(32), layer(32)],
        hidden_sizes: vec![],
        batch_size: CNN_BATCH,
        ..DqnConfig::default()
    };
    let mut fused = Dqn::for_images((4, 64, 64), NUM_ACTIONS, &config, 1)?;
    let mut candle = CandleReference::from_dqn(&fused)?;
    let frames =
        |rng: &mut ChaCha8Rng, n: usize| -> Vec<f32> { (0..n).map(|_| rng.random_range(0.0..1.0)).collect() };
    let batches: Vec<Batch> = (0..4)
        .map(|_| Batch {
            observations: frames(rng, CNN_BATCH * FRAME_LEN),
            next_observations: frames(rng, CNN_BATCH * FRAME_LEN),
            actions: (0..CNN_BATCH)
                .map(|_| rng.random_range(0..NUM_ACTIONS as u32))
                .collect(),
            rewards: (0..CNN_BATCH).map(|_| rng.random_range(-1.0..1.0)).collect(),
            terminated: (0..CNN_BATCH).map(|_| rng.random_bool(0.05)).collect(),
        })
        .collect();
    let observations: Vec<Vec<f32>> = (0..8).map(|_| frames(rng, FRAME_LEN)).collect();
    let lstm_config = DqnConfig {
        lstm: Some(256),
        ..config.clone()
    };
    let mut lstm = Dqn::for_images((4, 64, 64), NUM_ACTIONS, &lstm_config, 1)?;
    Ok(CnnFigures {
        lstm_ups: median_result(runs, || {
            updates_per_s(12, &batches, |b| Ok(lstm.train_on_batch(b)?))
        })?,
        lstm_act: median_result(runs, || {
            micros_per_action(200, &observations, |o| Ok(lstm.act_greedy(o)?))
        })?,
        candle_ups: median_result(runs, || updates_per_s(8, &batches, |b| Ok(candle.update(b)?)))?,
        fused_ups: median_result(runs, || {
            updates_per_s(40, &batches, |b| Ok(fused.train_on_batch(b)?))
        })?,
        candle_act: median_result(runs, || {
            micros_per_action(50, &observations, |o| Ok(candle.act_greedy(o)?))
        })?,
        fused_act: median_result(runs, || {
            micros_per_action(400, &observations, |o| Ok(fused.act_greedy(o)?))
        })?,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_nominal_clock_is_read_from_the_model_name_then_cpu_mhz() {
        let xeon =
            "processor\t: 0\nmodel name\t: Intel(R) Xeon(R) Processor @ 2.00GHz\ncpu MHz\t\t: 1999.998\n";
        assert_eq!(parse_nominal_ghz(xeon), (2.0, "nominal, model name"));
        let amd = "model name\t: AMD EPYC 7B12\ncpu MHz\t\t: 2250.000\n";
        assert_eq!(parse_nominal_ghz(amd), (2.25, "cpu MHz"));
        assert_eq!(parse_nominal_ghz(""), (2.0, "assumed"));
        let peak = Peak {
            lanes: 16,
            flops_per_lane: 2.0,
            fma_units: 2,
            ghz: 2.0,
            ghz_source: "test",
        };
        assert_eq!(peak.gflops(), 128.0);
    }
}
