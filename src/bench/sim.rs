//! `robobo-lab bench sim`.

use super::Figure;

/// Measures the sim figures, each the median of `runs` runs.
pub fn run(runs: usize) -> anyhow::Result<Vec<Figure>> {
    let _ = runs;
    anyhow::bail!("bench sim is not written yet")
}
