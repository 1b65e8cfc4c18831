//! `robobo-lab bench fsm`.

use super::Figure;

/// Measures the fsm figures, each the median of `runs` runs.
pub fn run(runs: usize) -> anyhow::Result<Vec<Figure>> {
    let _ = runs;
    anyhow::bail!("bench fsm is not written yet")
}
