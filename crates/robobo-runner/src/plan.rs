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

    /// Slice `index` of `count` (1-based), `None` unless `1 <= index <= count`.
    pub fn new(index: usize, count: usize) -> Option<Shard> {
        (1..=count).contains(&index).then_some(Shard { index, count })
    }

    /// K, 1-based.
    pub fn index(&self) -> usize {
        self.index
    }

    /// N, how many slices the grid is cut into.
    pub fn count(&self) -> usize {
        self.count
    }

    /// The slice of this task of a SLURM job array, from the variables SLURM sets in each task
    /// (`var` reads one, e.g. `|name| std::env::var(name).ok()`): the tasks of an array
    /// `--array=MIN-MAX[:STEP]` are numbered 1 to `SLURM_ARRAY_TASK_COUNT` in order of their ids, so
    /// `--array=3-7` runs slices 1/5 to 5/5, and `--array=0-8:4` slices 1/3 to 3/3.
    ///
    /// # Errors
    /// [`SlurmArrayError`] when a variable is missing or not a number, or when the array is not an evenly
    /// stepped range (`--array=1,3,8`), which cannot be numbered from the ids alone.
    pub fn from_slurm_array(var: impl Fn(&str) -> Option<String>) -> Result<Shard, SlurmArrayError> {
        let number = |name: &'static str| -> Result<Option<u64>, SlurmArrayError> {
            match var(name) {
                None => Ok(None),
                Some(value) => value
                    .trim()
                    .parse()
                    .map(Some)
                    .map_err(|_| SlurmArrayError::NotANumber { name, value }),
            }
        };
        let required = |name: &'static str| -> Result<u64, SlurmArrayError> {
            number(name)?.ok_or(SlurmArrayError::Missing { name })
        };
        let id = required("SLURM_ARRAY_TASK_ID")?;
        let min = required("SLURM_ARRAY_TASK_MIN")?;
        let count = required("SLURM_ARRAY_TASK_COUNT")?;
        let step = number("SLURM_ARRAY_TASK_STEP")?.unwrap_or(1);
        let max = number("SLURM_ARRAY_TASK_MAX")?;
        let array = format!(
            "SLURM_ARRAY_TASK_ID={id}, _MIN={min}, _MAX={}, _STEP={step}, _COUNT={count}",
            max.map_or_else(|| "unset".to_string(), |m| m.to_string())
        );
        let unmappable = |reason: &str| SlurmArrayError::Unmappable {
            array: array.clone(),
            reason: reason.to_string(),
        };
        if count == 0 || step == 0 {
            return Err(unmappable(
                "an array has at least one task and a step of at least 1",
            ));
        }
        let last = (count - 1)
            .checked_mul(step)
            .and_then(|span| span.checked_add(min));
        if max.is_some() && last != max {
            return Err(unmappable(
                "MIN + (COUNT - 1) x STEP is not MAX: the array is a list of ids (--array=1,3,8) or has \
                 gaps, not the range --array=MIN-MAX[:STEP]",
            ));
        }
        if id < min || (id - min) % step != 0 {
            return Err(unmappable("the task's id is not one of the range's ids"));
        }
        let index = (id - min) / step + 1;
        let (index, count) = (usize::try_from(index), usize::try_from(count));
        match (index, count) {
            (Ok(index), Ok(count)) if index <= count => Ok(Shard { index, count }),
            _ => Err(unmappable("the task's id lies past the range's last id")),
        }
    }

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

/// Why a SLURM array task's slice cannot be found.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum SlurmArrayError {
    /// A variable SLURM sets in every array task is missing.
    #[error(
        "--shard slurm: {name} is not set, so this is not a task of a SLURM job array (submit with \
         `sbatch --array=...`, or give --shard K/N)"
    )]
    Missing {
        /// The variable.
        name: &'static str,
    },
    /// A variable is not a whole number.
    #[error("--shard slurm: {name}={value:?} is not a whole number")]
    NotANumber {
        /// The variable.
        name: &'static str,
        /// Its value.
        value: String,
    },
    /// The array's ids cannot be numbered 1..COUNT.
    #[error(
        "--shard slurm: cannot map this array task to a slice ({array}): {reason}; submit the array as \
         --array=MIN-MAX[:STEP], or give each task --shard K/N"
    )]
    Unmappable {
        /// The array's variables.
        array: String,
        /// What does not fit.
        reason: String,
    },
}

/// What `--shard` says: a fixed slice `K/N`, or `slurm`, the slice of this task of a SLURM job array.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ShardSpec {
    /// Slice `K/N`.
    Fixed(Shard),
    /// From the SLURM array task's variables ([`Shard::from_slurm_array`]).
    Slurm,
}

impl ShardSpec {
    /// The slice to run for `--shard` given as `spec`: without `--shard`, the SLURM array task's slice when
    /// `SLURM_ARRAY_TASK_ID` is set, else the whole grid. `var` reads an environment variable.
    ///
    /// # Errors
    /// As [`Shard::from_slurm_array`].
    pub fn resolve(
        spec: Option<ShardSpec>,
        var: impl Fn(&str) -> Option<String>,
    ) -> Result<Shard, SlurmArrayError> {
        match spec {
            Some(ShardSpec::Fixed(shard)) => Ok(shard),
            Some(ShardSpec::Slurm) => Shard::from_slurm_array(var),
            None if var("SLURM_ARRAY_TASK_ID").is_some() => Shard::from_slurm_array(var),
            None => Ok(Shard::WHOLE),
        }
    }
}

impl FromStr for ShardSpec {
    type Err = String;

    fn from_str(text: &str) -> Result<Self, Self::Err> {
        if text.trim() == "slurm" {
            return Ok(ShardSpec::Slurm);
        }
        text.parse()
            .map(ShardSpec::Fixed)
            .map_err(|e: String| format!("{e}, or `slurm`"))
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

    /// The array variables as SLURM 22.05 set them in a task (read with `env | grep SLURM_ARRAY` inside
    /// `sbatch --array=...` jobs on the single-node cluster of `.ci/slurm-test.sh`).
    fn slurm(vars: &[(&str, &str)]) -> impl Fn(&str) -> Option<String> {
        let vars: Vec<(String, String)> = vars
            .iter()
            .map(|(k, v)| (format!("SLURM_ARRAY_TASK_{k}"), v.to_string()))
            .collect();
        move |name| vars.iter().find(|(k, _)| k == name).map(|(_, v)| v.clone())
    }

    #[test]
    fn a_slurm_array_task_runs_its_slice() {
        fn shard(vars: &[(&str, &str)]) -> Result<String, SlurmArrayError> {
            Shard::from_slurm_array(slurm(vars)).map(|s| s.to_string())
        }
        // --array=0-2: ids 0, 1, 2.
        let zero = [("MIN", "0"), ("MAX", "2"), ("STEP", "1"), ("COUNT", "3")];
        for (id, slice) in [("0", "1/3"), ("1", "2/3"), ("2", "3/3")] {
            assert_eq!(shard(&[&zero[..], &[("ID", id)]].concat()).unwrap(), slice);
        }
        // --array=3-7 need not start at 0.
        let from_three = [
            ("ID", "5"),
            ("MIN", "3"),
            ("MAX", "7"),
            ("STEP", "1"),
            ("COUNT", "5"),
        ];
        assert_eq!(shard(&from_three).unwrap(), "3/5");
        // --array=10-18:4: ids 10, 14, 18.
        let stepped = [("MIN", "10"), ("MAX", "18"), ("STEP", "4"), ("COUNT", "3")];
        assert_eq!(shard(&[&stepped[..], &[("ID", "14")]].concat()).unwrap(), "2/3");
        assert_eq!(shard(&[&stepped[..], &[("ID", "18")]].concat()).unwrap(), "3/3");
        // Without STEP and MAX (an older SLURM), a range from MIN is assumed.
        assert_eq!(
            shard(&[("ID", "8"), ("MIN", "7"), ("COUNT", "2")]).unwrap(),
            "2/2"
        );
    }

    #[test]
    fn a_slurm_array_that_cannot_be_numbered_is_refused_with_its_variables() {
        fn error(vars: &[(&str, &str)]) -> String {
            Shard::from_slurm_array(slurm(vars)).unwrap_err().to_string()
        }
        // --array=1,3,8: SLURM sets MIN=1, MAX=8, COUNT=3 (and STEP=1).
        let list = error(&[
            ("ID", "3"),
            ("MIN", "1"),
            ("MAX", "8"),
            ("STEP", "1"),
            ("COUNT", "3"),
        ]);
        assert_eq!(
            list,
            "--shard slurm: cannot map this array task to a slice (SLURM_ARRAY_TASK_ID=3, _MIN=1, _MAX=8, \
             _STEP=1, _COUNT=3): MIN + (COUNT - 1) x STEP is not MAX: the array is a list of ids \
             (--array=1,3,8) or has gaps, not the range --array=MIN-MAX[:STEP]; submit the array as \
             --array=MIN-MAX[:STEP], or give each task --shard K/N"
        );
        let off_step = error(&[
            ("ID", "12"),
            ("MIN", "10"),
            ("MAX", "18"),
            ("STEP", "4"),
            ("COUNT", "3"),
        ]);
        assert!(
            off_step.contains("the task's id is not one of the range's ids"),
            "{off_step}"
        );
        let before = error(&[("ID", "2"), ("MIN", "3"), ("COUNT", "2")]);
        assert!(before.contains("not one of the range's ids"), "{before}");
        let past = error(&[("ID", "9"), ("MIN", "3"), ("COUNT", "2")]);
        assert!(past.contains("past the range's last id"), "{past}");
        assert_eq!(
            error(&[("ID", "1"), ("COUNT", "2")]),
            "--shard slurm: SLURM_ARRAY_TASK_MIN is not set, so this is not a task of a SLURM job array \
             (submit with `sbatch --array=...`, or give --shard K/N)"
        );
        assert_eq!(
            error(&[("ID", "x1"), ("MIN", "0"), ("COUNT", "2")]),
            "--shard slurm: SLURM_ARRAY_TASK_ID=\"x1\" is not a whole number"
        );
        let zero_step = error(&[("ID", "1"), ("MIN", "1"), ("STEP", "0"), ("COUNT", "1")]);
        assert!(zero_step.contains("a step of at least 1"), "{zero_step}");
    }

    #[test]
    fn without_shard_a_slurm_array_task_is_detected() {
        let task = slurm(&[
            ("ID", "4"),
            ("MIN", "3"),
            ("MAX", "4"),
            ("STEP", "1"),
            ("COUNT", "2"),
        ]);
        assert_eq!(ShardSpec::resolve(None, &task).unwrap().to_string(), "2/2");
        assert_eq!(ShardSpec::resolve(None, |_| None).unwrap(), Shard::WHOLE);
        let fixed = "1/4".parse::<ShardSpec>().unwrap();
        assert_eq!(ShardSpec::resolve(Some(fixed), &task).unwrap().to_string(), "1/4");
        let spec = "slurm".parse::<ShardSpec>().unwrap();
        assert_eq!(ShardSpec::resolve(Some(spec), &task).unwrap().to_string(), "2/2");
        assert!(ShardSpec::resolve(Some(spec), |_| None).is_err());
        assert!(
            "sluRm"
                .parse::<ShardSpec>()
                .unwrap_err()
                .ends_with(", or `slurm`")
        );
    }

    #[test]
    fn the_slices_of_a_grid_hold_every_run_once() {
        let runs: Vec<RunKey> = (0..10)
            .map(|seed| RunKey {
                task: "avoid".into(),
                reward: RewardVariant {
                    machine: "observation".into(),
                    phase_observation: false,
                    counterfactual: false,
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
                counterfactual: false,
            },
            seed: 4,
        };
        assert_eq!(key.id(), "push_home__state_machine_with_phase__s4");
        assert_eq!(key.cell(), "push_home__state_machine_with_phase");
    }
}
