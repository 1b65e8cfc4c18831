//! `robobo-lab bench agent`.

use super::Figure;

/// Measures the agent figures, each the median of `runs` runs.
pub fn run(runs: usize) -> anyhow::Result<Vec<Figure>> {
    let _ = runs;
    anyhow::bail!("bench agent is not written yet")
}
