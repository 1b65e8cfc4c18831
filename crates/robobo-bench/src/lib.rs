//! robobo-lab's speed figures, behind `robobo-lab bench fsm|sim|agent|train|inference`: one line per figure,
//! `name value unit` ([`Figure`]), each a median of several runs, and each speed beside a baseline
//! measured in the same run (the bare rapier step, the straightforward candle loop, a random policy).
//!
//! - [`fsm::run`]: the reward machine's step, counterfactual evaluation and import;
//! - [`inference::run`]: inferring a minimal reward machine against episodes, states and labels;
//! - [`sim::run`]: the simulator's step and its parts (physics, IR, camera);
//! - [`agent::run`]: the DQN's update and action against candle's tensor API, and the FMA ceiling;
//! - [`train::run`]: the quick preset's collect cell trained through the runner's own setup, beside each
//!   of its parts measured alone.
//!
//! # Example
//!
//! ```
//! use robobo_bench::{Figure, median_of};
//!
//! let mut calls = 0.0;
//! let value = median_of(5, || { calls += 1.0; calls }); // 1, 2, 3, 4, 5
//! assert_eq!(Figure::new("demo counter", value, "calls").to_string(), "demo counter 3.00 calls");
//! ```

#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used, clippy::panic))]
#![deny(missing_docs)]

use std::collections::BTreeMap;
use std::fmt;
use std::time::Instant;

pub mod agent;
pub mod fsm;
pub mod inference;
pub mod sim;
pub mod train;

/// Why a measurement could not be taken: the error of the crate that was measured.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// The agent refused a setting or a step.
    #[error(transparent)]
    Agent(#[from] ::agent::Error),
    /// The simulator refused a task or a step.
    #[error(transparent)]
    Sim(#[from] robobo_sim::SimError),
    /// A reward machine did not load or bind.
    #[error(transparent)]
    Machine(#[from] reward_fsm::Error),
    /// A reward machine refused a step.
    #[error(transparent)]
    MachineStep(#[from] reward_fsm::StepError),
    /// A scenario could not be found or composed.
    #[error(transparent)]
    Compose(#[from] robobo_compose::Error),
    /// The runner's setup of a cell failed.
    #[error(transparent)]
    Runner(#[from] robobo_runner::Error),
    /// Inferring a reward machine ran out of its time limit.
    #[error(transparent)]
    Inference(reward_inference::Error),
    /// The benchmark's own inputs do not fit (e.g. a preset without the cell it measures).
    #[error("{0}")]
    Invalid(String),
}

/// The bench's result type.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// One measured figure, printed as `name value unit`.
#[derive(Debug, Clone, PartialEq)]
pub struct Figure {
    /// What was measured, e.g. `collect agent_steps_per_s` (a group and a name, separated by a space).
    pub name: String,
    /// The median over the runs.
    pub value: f64,
    /// The unit, e.g. `steps/s` or `ns/step`.
    pub unit: String,
}

impl Figure {
    /// A figure named `name`, of `value` in `unit`.
    pub fn new(name: impl Into<String>, value: f64, unit: impl Into<String>) -> Self {
        Self {
            name: name.into(),
            value,
            unit: unit.into(),
        }
    }
}

impl fmt::Display for Figure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        // Three significant digits at least, no exponent: a person reads these side by side.
        let value = if self.value.abs() >= 100.0 {
            format!("{:.0}", self.value)
        } else if self.value.abs() >= 1.0 {
            format!("{:.2}", self.value)
        } else {
            format!("{:.4}", self.value)
        };
        write!(f, "{} {} {}", self.name, value, self.unit)
    }
}

/// The median of `values` (the mean of the two middle values for an even count; the report's
/// [`robobo_report::median`]); NaN for none.
pub fn median(values: &[f64]) -> f64 {
    robobo_report::median(values).unwrap_or(f64::NAN)
}

/// Runs `measure` `runs` times and returns the median of what it returned.
pub fn median_of(runs: usize, mut measure: impl FnMut() -> f64) -> f64 {
    let values: Vec<f64> = (0..runs.max(1)).map(|_| measure()).collect();
    median(&values)
}

/// Runs `measure` `runs` times (after one warm-up) and returns the median, or the first error any run
/// returned.
pub(crate) fn median_result(runs: usize, mut measure: impl FnMut() -> Result<f64>) -> Result<f64> {
    measure()?;
    let mut error = None;
    let value = median_of(runs, || match measure() {
        Ok(v) => v,
        Err(e) => {
            error.get_or_insert(e);
            f64::NAN
        }
    });
    match error {
        Some(e) => Err(e),
        None => Ok(value),
    }
}

/// Nanoseconds this thread has spent on a CPU (Linux's `/proc/thread-self/schedstat`), if known.
///
/// On a shared machine wall time includes the time other processes hold the core; on-CPU time does not,
/// so it is what "nanoseconds per step on one core" means. Wall time is reported beside it.
pub(crate) fn thread_cpu_ns() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    text.split_whitespace().next()?.parse().ok()
}

/// On-CPU nanoseconds of every thread of this process, by thread id (Linux's
/// `/proc/self/task/<tid>/schedstat`); `None` where the kernel does not report them.
fn thread_run_times() -> Option<BTreeMap<u64, u64>> {
    let mut times = BTreeMap::new();
    for entry in std::fs::read_dir("/proc/self/task").ok()? {
        let entry = entry.ok()?;
        let Ok(tid) = entry.file_name().to_string_lossy().parse::<u64>() else {
            continue;
        };
        // A thread may end between the listing and the read: it is then simply not counted.
        if let Ok(text) = std::fs::read_to_string(entry.path().join("schedstat"))
            && let Some(ns) = text.split_whitespace().next().and_then(|v| v.parse().ok())
        {
            times.insert(tid, ns);
        }
    }
    Some(times)
}

/// Runs `work` and counts the threads of this process that ran on a CPU meanwhile and are still alive
/// at its end (their on-CPU time grew, or they were started and ran), as a thread pool's workers are:
/// the parallelism `work` really used, whatever any setting says. `None` where the kernel does not
/// report per-thread run times.
pub fn threads_on_cpu<R>(work: impl FnOnce() -> R) -> (R, Option<usize>) {
    let before = thread_run_times();
    let result = work();
    let after = thread_run_times();
    let count = before.zip(after).map(|(before, after)| {
        after
            .iter()
            .filter(|&(tid, ns)| before.get(tid).is_none_or(|b| ns > b))
            .count()
    });
    (result, count)
}

/// Seconds taken by `work`.
pub fn seconds(work: impl FnOnce()) -> f64 {
    let start = Instant::now();
    work();
    start.elapsed().as_secs_f64()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn median_of_odd_and_even_counts() {
        assert_eq!(median(&[3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(&[4.0, 1.0, 3.0, 2.0]), 2.5);
        assert!(median(&[]).is_nan());
    }

    #[test]
    fn threads_on_cpu_counts_the_threads_that_ran() {
        use std::sync::mpsc;
        let spin = || {
            let start = Instant::now();
            let mut x = 0u64;
            while start.elapsed().as_millis() < 30 {
                x = std::hint::black_box(x.wrapping_add(1));
            }
        };
        let ((), alone) = threads_on_cpu(spin);
        // Two workers that spin when told and stay alive until the count is taken (like a pool's).
        let (done_tx, done_rx) = mpsc::channel();
        let mut go = Vec::new();
        let mut stop = Vec::new();
        let workers: Vec<_> = (0..2)
            .map(|_| {
                let (go_tx, go_rx) = mpsc::channel::<()>();
                let (stop_tx, stop_rx) = mpsc::channel::<()>();
                go.push(go_tx);
                stop.push(stop_tx);
                let done = done_tx.clone();
                std::thread::spawn(move || {
                    go_rx.recv().unwrap();
                    spin();
                    done.send(()).unwrap();
                    stop_rx.recv().unwrap();
                })
            })
            .collect();
        let ((), with_two) = threads_on_cpu(|| {
            go.iter().for_each(|g| g.send(()).unwrap());
            (0..2).for_each(|_| done_rx.recv().unwrap());
        });
        stop.iter().for_each(|s| s.send(()).unwrap());
        workers.into_iter().for_each(|w| w.join().unwrap());
        match (alone, with_two) {
            // At least this thread, then it and the two workers (other test threads may add to both).
            (Some(alone), Some(with_two)) => {
                assert!(alone >= 1, "{alone}");
                assert!(with_two >= 3, "{with_two}");
            }
            _ => assert!(!std::path::Path::new("/proc/self/task").exists()),
        }
    }

    #[test]
    fn figure_prints_name_value_unit() {
        assert_eq!(
            Figure::new("collect agent_steps_per_s", 12345.4, "steps/s").to_string(),
            "collect agent_steps_per_s 12345 steps/s"
        );
        assert_eq!(
            Figure::new("step", 42.123, "ns/step").to_string(),
            "step 42.12 ns/step"
        );
    }
}
