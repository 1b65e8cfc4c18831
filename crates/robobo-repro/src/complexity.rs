//! Seed 000's complexity argument, measured: splitting a state in two grows the system
//! `(I - gamma P) v = r` from N to N + 1 states, which costs `solve(N + 1) - solve(N)` (O(N^2) more for a
//! dense O(N^3) solve); the combined reward instead costs its own evaluation per visit. The seed's claim:
//! the combined state wins while its reward costs less than that difference per sampling estimate, so a
//! reward that costs more than O(N^2) per estimate must lose as N grows.
//!
//! Measured here, per N: the median time of one dense solve with N and with N + 1 states (a fully
//! connected random substochastic P, the seed's worst case), and the median time of one evaluation of
//! the combined reward machine (a real `reward_fsm` step on grasp signals). Reward costs per estimate are
//! then compared for a reward visited once, N times, and for synthetic rewards that do the combined
//! evaluation plus N^2 or N^3 multiply-adds (a reward whose cost grows with the state space).

use std::hint::black_box;
use std::time::Instant;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use reward_fsm::Machine;
use robobo_sim::{GraspEnv, GraspTask};

use crate::error::ReproError;

/// One row of the complexity table (times in nanoseconds).
#[derive(Debug, Clone, PartialEq)]
pub struct ComplexityRow {
    /// States before the split.
    pub n: usize,
    /// Median time of one solve with N states.
    pub solve_n: f64,
    /// Median time of one solve with N + 1 states.
    pub solve_n1: f64,
    /// What the split's extra state costs: the median of paired `solve(N + 1) - solve(N)`.
    pub split_cost: f64,
    /// One combined reward evaluation (the same at every N).
    pub reward_once: f64,
    /// The combined reward visited N times per estimate.
    pub reward_n_visits: f64,
    /// A reward doing N^2 extra multiply-adds per evaluation.
    pub reward_quadratic: f64,
    /// A reward doing N^3 extra multiply-adds per evaluation.
    pub reward_cubic: f64,
}

/// The sizes measured by default.
pub const DEFAULT_SIZES: [usize; 10] = [4, 8, 16, 32, 48, 64, 96, 128, 192, 256];

fn median(mut xs: Vec<f64>) -> f64 {
    xs.sort_by(f64::total_cmp);
    xs[xs.len() / 2]
}

/// Median nanoseconds of `f` over `repeats` timings of `inner` calls each.
fn time_ns(repeats: usize, inner: usize, mut f: impl FnMut()) -> f64 {
    median(
        (0..repeats.max(1))
            .map(|_| {
                let start = Instant::now();
                for _ in 0..inner {
                    f();
                }
                start.elapsed().as_nanos() as f64 / inner as f64
            })
            .collect(),
    )
}

fn random_system(n: usize, rng: &mut ChaCha8Rng) -> (Vec<f64>, Vec<f64>) {
    let mut p = vec![0.0; n * n];
    for row in p.chunks_mut(n) {
        let weights: Vec<f64> = (0..n).map(|_| rng.random_range(0.0..1.0)).collect();
        let total: f64 = weights.iter().sum::<f64>() * 1.05; // 5% chance of ending per step
        for (x, w) in row.iter_mut().zip(weights) {
            *x = w / total;
        }
    }
    let r = (0..n).map(|_| rng.random_range(-1.0..1.0)).collect();
    (p, r)
}

/// Median times of a solve with N and with N + 1 states and the median of their paired differences,
/// the two sizes timed alternately so that a noisy machine disturbs both alike.
fn solve_pair_ns(n: usize, repeats: usize, rng: &mut ChaCha8Rng) -> Result<(f64, f64, f64), ReproError> {
    let (p, r) = random_system(n, rng);
    let (p1, r1) = random_system(n + 1, rng);
    agent::solve_markov_reward(&p, &r, 0.95)?;
    agent::solve_markov_reward(&p1, &r1, 0.95)?;
    let inner = (400_000 / (n * n * n).max(1)).clamp(1, 4000);
    let (mut small, mut large, mut diff) = (Vec::new(), Vec::new(), Vec::new());
    for _ in 0..repeats.max(1) {
        let a = time_ns(1, inner, || {
            let _ = black_box(agent::solve_markov_reward(black_box(&p), black_box(&r), 0.95));
        });
        let b = time_ns(1, inner, || {
            let _ = black_box(agent::solve_markov_reward(black_box(&p1), black_box(&r1), 0.95));
        });
        small.push(a);
        large.push(b);
        diff.push(b - a);
    }
    Ok((median(small), median(large), median(diff)))
}

/// Measures the table for `sizes`, `repeats` timings per median.
pub fn measure(
    task: &GraspTask,
    combined: &Machine,
    sizes: &[usize],
    repeats: usize,
) -> Result<Vec<ComplexityRow>, ReproError> {
    let mut env = GraspEnv::new(task);
    env.reset(0);
    env.step(3).map_err(|e| ReproError::Grasp(e.into()))?;
    env.step(4).map_err(|e| ReproError::Grasp(e.into()))?;
    let signals = env.signals().to_vec();
    let mut bound = combined.bind(env.signal_names(), 0.95)?;
    bound.reset_with(&signals)?;
    // The combined machine ends its episode on this (lift) step, so every evaluation needs a reset first;
    // the reset is timed alone and subtracted.
    let reset_and_step = time_ns(repeats, 20_000, || {
        bound.reset();
        black_box(
            bound
                .step(black_box(&signals))
                .map(|s| s.reward)
                .unwrap_or(f64::NAN),
        );
    });
    let reset_only = time_ns(repeats, 20_000, || {
        bound.reset();
        black_box(bound.phase());
    });
    let reward_once = (reset_and_step - reset_only).max(1.0);
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let mut rows = Vec::with_capacity(sizes.len());
    for &n in sizes {
        let (solve_n, solve_n1, split_cost) = solve_pair_ns(n, repeats, &mut rng)?;
        let work = |count: usize| {
            let mut acc = 0.0f64;
            for i in 0..count {
                acc = black_box(acc.mul_add(0.999_999, i as f64));
            }
            acc
        };
        let quadratic_work = time_ns(repeats, 1 + 20_000 / (n * n), || {
            black_box(work(n * n));
        });
        let cubic_work = time_ns(repeats, 1 + 200_000 / (n * n * n), || {
            black_box(work(n * n * n));
        });
        rows.push(ComplexityRow {
            n,
            solve_n,
            solve_n1,
            split_cost,
            reward_once,
            reward_n_visits: reward_once * n as f64,
            reward_quadratic: reward_once + quadratic_work,
            reward_cubic: reward_once + cubic_work,
        });
    }
    Ok(rows)
}

/// The measured N at which the combined state is the cheaper choice: its reward per estimate, `cost(row)`,
/// costs less than the split's extra state.
pub fn combined_cheaper_at(rows: &[ComplexityRow], cost: impl Fn(&ComplexityRow) -> f64) -> Vec<usize> {
    rows.iter()
        .filter(|r| cost(r) < r.split_cost)
        .map(|r| r.n)
        .collect()
}
