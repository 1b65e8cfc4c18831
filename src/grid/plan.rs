//! Which runs a grid is made of, and which of them one shard runs.

use std::fmt;
use std::str::FromStr;

use super::preset::{Preset, RewardVariant};

/// One run of a grid: a task, a reward variant and a seed.
#[derive(Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct RunKey {
    /// The task's name or path, as the preset gives it.
    pub task: String,
    /// The reward variant.
    pub reward: RewardVariant,
    /// The run's seed: it seeds the agent and every training episode.
    pub seed: u64,
}

impl RunKey {
    /// The run's directory name: `<task>__<reward label>__s<seed>`.
    pub fn id(&self) -> String {
        format!(
            "{}__{}__s{}",
            task_label(&self.task),
            self.reward.label(),
            self.seed
        )
    }

    /// The cell this run belongs to: `<task>__<reward label>`.
    pub fn cell(&self) -> String {
        format!("{}__{}", task_label(&self.task), self.reward.label())
    }
}

/// A task's label in results: its file stem.
pub fn task_label(task: &str) -> String {
    std::path::Path::new(task)
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or(task)
        .to_string()
}

/// Every run of `preset`, seed-major (all cells of seed 0 first), so that an interrupted grid has results in
/// every cell as early as possible.
pub fn runs_of(preset: &Preset) -> Vec<RunKey> {
    let file = &preset.file;
    let mut runs = Vec::new();
    for seed in file.first_seed..file.first_seed + file.seeds {
        for task in &file.tasks {
            for reward in &file.rewards {
                runs.push(RunKey {
                    task: task.clone(),
                    reward: reward.clone(),
                    seed,
                });
            }
        }
    }
    runs
}

/// Slice `K/N` of a grid (1-based K): the runs whose position in the plan is K-1 modulo N. The N slices
/// together hold every run exactly once, so a cluster's job array can spread a grid.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    index: usize,
    count: usize,
}

impl Shard {
    /// The whole grid: `1/1`.
    pub const WHOLE: Shard = Shard { index: 1, count: 1 };

    /// Whether the run at `position` of the plan belongs to this shard.
    pub fn holds(&self, position: usize) -> bool {
        position % self.count == self.index - 1
    }

    /// Keeps this shard's runs of `runs`.
    pub fn select(&self, runs: Vec<RunKey>) -> Vec<RunKey> {
        runs.into_iter()
            .enumerate()
            .filter(|(i, _)| self.holds(*i))
            .map(|(_, r)| r)
            .collect()
    }
}

impl FromStr for Shard {
    type Err = String;

    fn from_str(text: &str) -> Result<Self, Self::Err> {
        let bad = || format!("shard {text:?} is not K/N with 1 <= K <= N (e.g. 2/8)");
        let (k, n) = text.split_once('/').ok_or_else(bad)?;
        let index: usize = k.trim().parse().map_err(|_| bad())?;
        let count: usize = n.trim().parse().map_err(|_| bad())?;
        if index == 0 || count == 0 || index > count {
            return Err(bad());
        }
        Ok(Shard { index, count })
    }
}

impl fmt::Display for Shard {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_parse_and_refuse_nonsense() {
        assert_eq!("2/8".parse::<Shard>().unwrap().to_string(), "2/8");
        for bad in ["0/3", "4/3", "1/0", "x/2", "3"] {
            assert!(bad.parse::<Shard>().is_err(), "{bad}");
        }
    }

    #[test]
    fn the_slices_of_a_grid_hold_every_run_once() {
        let runs: Vec<RunKey> = (0..10)
            .map(|seed| RunKey {
                task: "avoid".into(),
                reward: RewardVariant {
                    machine: "observation".into(),
                    phase_observation: false,
                },
                seed,
            })
            .collect();
        let slices: Vec<Vec<RunKey>> = (1..=3)
            .map(|k| format!("{k}/3").parse::<Shard>().unwrap().select(runs.clone()))
            .collect();
        assert_eq!(slices.iter().map(Vec::len).collect::<Vec<_>>(), [4, 3, 3]);
        let mut joined: Vec<RunKey> = slices.concat();
        joined.sort();
        assert_eq!(joined, runs);
    }

    #[test]
    fn run_ids_name_task_reward_and_seed() {
        let key = RunKey {
            task: "scenarios/tasks/push_home.ron".into(),
            reward: RewardVariant {
                machine: "state_machine".into(),
                phase_observation: true,
            },
            seed: 4,
        };
        assert_eq!(key.id(), "push_home__state_machine_with_phase__s4");
        assert_eq!(key.cell(), "push_home__state_machine_with_phase");
    }
}
