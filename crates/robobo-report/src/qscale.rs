//! The Q-values' scale per cell: the median over seeds of each run's `max_q` (the mean over its probe set
//! of the online network's largest Q-value, measured after every training episode), so that a diverging
//! learner shows in every grid. Runs without the measurement are left out.

use super::runs::{RunSeries, group_by_cell};
use super::stats::median;

/// The training episodes (1-based) at which [`CellQScale`] reads the median max-Q (and at the last).
pub const Q_SCALE_EPISODES: [usize; 3] = [50, 100, 200];

/// One cell's Q-value scale over its seeds.
#[derive(Debug, Clone, PartialEq)]
pub struct CellQScale {
    /// The task.
    pub task: String,
    /// The reward function.
    pub reward: String,
    /// How many runs carried the measurement.
    pub seeds: usize,
    /// The median over seeds of max-Q after each episode of [`Q_SCALE_EPISODES`] (`None` where no run
    /// had as many episodes).
    pub at: [Option<f64>; 3],
    /// The median over seeds of max-Q after each run's last episode.
    pub last: Option<f64>,
    /// The median over seeds of each run's largest max-Q over its episodes.
    pub peak: Option<f64>,
    /// Per training episode (1-based), the median over seeds of max-Q, where any run has a value.
    pub per_episode: Vec<(usize, f64)>,
}

/// The cells whose runs measured the Q-scale, by task and reward function name.
pub fn cell_q_scales(runs: &[RunSeries]) -> Vec<CellQScale> {
    let Ok(grouped) = group_by_cell(runs) else {
        return Vec::new();
    };
    let mut cells = Vec::new();
    for ((task, reward), runs) in &grouped {
        let measured: Vec<&Vec<Option<f64>>> = (runs.iter())
            .map(|r| &r.max_q)
            .filter(|q| q.iter().any(Option::is_some))
            .collect();
        if measured.is_empty() {
            continue;
        }
        let at_episode = |e: usize| -> Option<f64> {
            let values: Vec<f64> = measured
                .iter()
                .filter_map(|q| q.get(e - 1).copied().flatten())
                .collect();
            median(&values)
        };
        let episodes = measured.iter().map(|q| q.len()).max().unwrap_or(0);
        let last: Vec<f64> = measured
            .iter()
            .filter_map(|q| q.last().copied().flatten())
            .collect();
        let peak: Vec<f64> = (measured.iter())
            .filter_map(|q| q.iter().flatten().copied().reduce(f64::max))
            .collect();
        cells.push(CellQScale {
            task: task.clone(),
            reward: reward.clone(),
            seeds: measured.len(),
            at: Q_SCALE_EPISODES.map(at_episode),
            last: median(&last),
            peak: median(&peak),
            per_episode: (1..=episodes).filter_map(|e| Some((e, at_episode(e)?))).collect(),
        });
    }
    cells
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::runs::tests::run;

    #[test]
    fn medians_over_seeds_skip_missing_values_and_unmeasured_runs() {
        let with = |seed, q: Vec<Option<f64>>| RunSeries {
            max_q: q,
            ..run("collect", "observation", seed, 1.0)
        };
        let runs = [
            with(0, vec![Some(1.0), Some(4.0), Some(3.0)]),
            with(1, vec![Some(3.0), None, Some(10.0)]),
            with(2, vec![Some(2.0), Some(6.0), Some(5.0)]),
            run("collect", "ground_truth", 0, 1.0),
        ];
        let cells = cell_q_scales(&runs);
        assert_eq!(cells.len(), 1, "the unmeasured cell is left out");
        let c = &cells[0];
        assert_eq!(
            (c.task.as_str(), c.reward.as_str(), c.seeds),
            ("collect", "observation", 3)
        );
        // Episode 2: seeds 0 and 2 only, median of 4 and 6.
        assert_eq!(c.per_episode, vec![(1, 2.0), (2, 5.0), (3, 5.0)]);
        assert_eq!(c.last, Some(5.0));
        // Peaks 4, 10, 6.
        assert_eq!(c.peak, Some(6.0));
        assert_eq!(c.at, [None, None, None]);
    }
}
