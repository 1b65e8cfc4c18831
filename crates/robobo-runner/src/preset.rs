//! Grid presets (`scenarios/grids/*.ron`): which tasks, reward functions and seeds, and how long to train.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// The most seeds a preset may run per cell.
pub const MAX_SEEDS: u64 = 10_000;
/// The most training (per task) or evaluation episodes a preset may ask for per run.
pub const MAX_EPISODES: u32 = 1_000_000;

/// A grid preset as written in its RON file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PresetFile {
    /// The tasks, by name (`scenarios/tasks/<name>.ron`) or path.
    pub tasks: Vec<String>,
    /// The reward functions: a reward machine each, optionally with its phase appended to the observation.
    pub rewards: Vec<RewardVariant>,
    /// How many seeds per cell: seeds `first_seed .. first_seed + seeds`.
    pub seeds: u64,
    /// The first seed.
    #[serde(default)]
    pub first_seed: u64,
    /// The agent settings, by name (`scenarios/agents/<name>.ron`) or path.
    pub agent: String,
    /// Training episodes per task (every task must be listed).
    pub episodes: BTreeMap<String, u32>,
    /// Greedy evaluation episodes after training; the final task metric is their mean.
    pub eval_episodes: u32,
    /// Whether to render a GIF of each cell's final greedy policy (seed `first_seed`).
    #[serde(default = "default_true")]
    pub gifs: bool,
    /// Train on the deployable observation (`robobo_sim::interface`): each task's IR sensors become the
    /// course interface's 16-ray layout ([`robobo_sim::interface::COURSE_IR`]), so that the policy sees
    /// what `IRobobo.read_irs()` gives and `robobo-lab export` can carry it to the robot. Default `false`.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub deployable: bool,
    /// Domain randomization for every task of the grid (a task file's `randomize`, see robobo-sim's
    /// FORMAT.md), replacing the tasks' own. Default none: each task as its file says.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub randomize: Option<robobo_sim::Randomization>,
}

fn default_true() -> bool {
    true
}

/// One column of the grid: a reward machine, and whether the agent also sees the machine's phase.
#[derive(Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RewardVariant {
    /// The reward machine, by name (`scenarios/rewards/<name>.ron`) or path.
    pub machine: String,
    /// Append the machine's one-hot phase to the observation (a phase-dependent reward is not Markov in the
    /// observation alone; this variant shows whether that matters).
    #[serde(default)]
    pub phase_observation: bool,
    /// Counterfactual experience (CRM): the task offers the step as seen from every phase of the machine
    /// and the agent's [`agent::DqnConfig::counterfactual`] is turned on for these runs, so each
    /// environment step stores one experience per phase. Needs `phase_observation`. Default `false`.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub counterfactual: bool,
}

impl RewardVariant {
    /// The label of this variant in results: the machine's name, with `_with_phase` when the phase is
    /// observed and `_crm` with counterfactual experience.
    pub fn label(&self) -> String {
        let name = Path::new(&self.machine)
            .file_stem()
            .and_then(|s| s.to_str())
            .unwrap_or(&self.machine);
        let phase = if self.phase_observation { "_with_phase" } else { "" };
        let crm = if self.counterfactual { "_crm" } else { "" };
        format!("{name}{phase}{crm}")
    }
}

/// A validated preset: every list non-empty, every task has an episode count.
#[derive(Debug, Clone, PartialEq)]
pub struct Preset {
    /// The preset's name (its file stem).
    pub name: String,
    /// The file it came from.
    pub path: PathBuf,
    /// What the file says.
    pub file: PresetFile,
}

impl Preset {
    /// Reads and validates the preset at `path`.
    pub fn load(path: &Path) -> Result<Self> {
        let text = crate::error::read_text(path)?;
        Self::parse(&text, path)
    }

    /// Parses and validates a preset's text; `path` names it in errors.
    pub fn parse(text: &str, path: &Path) -> Result<Self> {
        let file: PresetFile = ron::Options::default().from_str(text).map_err(|e| Error::File {
            path: path.to_path_buf(),
            line: e.span.start.line,
            column: e.span.start.col,
            message: e.code.to_string(),
        })?;
        // The error names `field` and is placed at the value of `at` (a path for `ron_locate::value`).
        let invalid_at = |field: &str, at: &str, message: String| {
            let position = ron_locate::value(text, at);
            Error::File {
                path: path.to_path_buf(),
                line: position.line,
                column: position.column,
                message: format!("field `{field}`: {message}"),
            }
        };
        let invalid = |field: &str, message: String| invalid_at(field, field, message);
        if file.tasks.is_empty() {
            return Err(invalid("tasks", "lists no task".into()));
        }
        if let Some(randomize) = &file.randomize {
            randomize.check(&|field, message| {
                let field = format!("randomize.{field}");
                invalid_at(&field, &field, message)
            })?;
        }
        if file.rewards.is_empty() {
            return Err(invalid("rewards", "lists no reward machine".into()));
        }
        if file.seeds == 0 {
            return Err(invalid("seeds", "must be at least 1".into()));
        }
        // A grid's work is bounded by its declared sizes: at most MAX_SEEDS seeds from a first seed that
        // leaves room for them, MAX_EPISODES training and evaluation episodes per run.
        if file.seeds > MAX_SEEDS {
            return Err(invalid(
                "seeds",
                format!("must be at most {MAX_SEEDS} (got {})", file.seeds),
            ));
        }
        if file.first_seed.checked_add(file.seeds).is_none() {
            return Err(invalid(
                "first_seed",
                format!(
                    "first_seed + seeds must fit in 64 bits (got {} + {})",
                    file.first_seed, file.seeds
                ),
            ));
        }
        if file.eval_episodes > MAX_EPISODES {
            return Err(invalid(
                "eval_episodes",
                format!("must be at most {MAX_EPISODES} (got {})", file.eval_episodes),
            ));
        }
        if let Some((task, n)) = file.episodes.iter().find(|(_, n)| **n > MAX_EPISODES) {
            return Err(invalid(
                "episodes",
                format!("task {task:?} has {n} episodes, more than {MAX_EPISODES}"),
            ));
        }
        if file.eval_episodes == 0 {
            return Err(invalid("eval_episodes", "must be at least 1".into()));
        }
        for task in &file.tasks {
            match file.episodes.get(task) {
                None => {
                    return Err(invalid(
                        "episodes",
                        format!("gives no episode count for task {task:?}"),
                    ));
                }
                Some(0) => {
                    return Err(invalid_at(
                        "episodes",
                        &format!("episodes.{task:?}"),
                        format!("task {task:?} has 0 episodes"),
                    ));
                }
                Some(_) => {}
            }
        }
        if let Some(extra) = file.episodes.keys().find(|k| !file.tasks.contains(k)) {
            return Err(invalid_at(
                "episodes",
                &format!("episodes.{extra:?}"),
                format!(
                    "names task {extra:?}, which is not in `tasks` ({})",
                    file.tasks.join(", ")
                ),
            ));
        }
        let labels: Vec<String> = file.rewards.iter().map(RewardVariant::label).collect();
        if let Some(second) = (1..labels.len()).find(|&i| labels[..i].contains(&labels[i])) {
            return Err(invalid_at(
                "rewards",
                &format!("rewards[{second}].machine"),
                format!("lists {:?} twice", labels[second]),
            ));
        }
        let name = robobo_compose::stem(path);
        Ok(Self {
            name,
            path: path.to_path_buf(),
            file,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = r#"(
        tasks: ["avoid", "collect"],
        rewards: [(machine: "ground_truth"), (machine: "state_machine", phase_observation: true)],
        seeds: 2,
        agent: "quick",
        episodes: {"avoid": 10, "collect": 20},
        eval_episodes: 3,
    )"#;

    #[test]
    fn a_good_preset_loads_with_defaults() {
        let preset = Preset::parse(GOOD, Path::new("grids/tiny.ron")).unwrap();
        assert_eq!(preset.name, "tiny");
        assert_eq!(preset.file.first_seed, 0);
        assert!(preset.file.gifs);
        let labels: Vec<String> = preset.file.rewards.iter().map(RewardVariant::label).collect();
        assert_eq!(labels, ["ground_truth", "state_machine_with_phase"]);
    }

    #[test]
    fn a_missing_episode_count_names_the_field_and_task() {
        let text = GOOD.replace(r#""collect": 20"#, "");
        let error = Preset::parse(&text, Path::new("g.ron")).unwrap_err().to_string();
        assert_eq!(
            error,
            r#"g.ron:6:19: field `episodes`: gives no episode count for task "collect""#
        );
    }

    #[test]
    fn an_unknown_field_is_a_ron_error_with_its_position() {
        let text = GOOD.replace("seeds: 2,", "seedz: 2,");
        let error = Preset::parse(&text, Path::new("g.ron")).unwrap_err().to_string();
        assert!(error.starts_with("g.ron:4:"), "{error}");
        assert!(error.contains("seedz"), "{error}");
    }

    #[test]
    fn a_reward_listed_twice_is_refused() {
        let text = GOOD.replace(
            r#"(machine: "state_machine", phase_observation: true)"#,
            r#"(machine: "ground_truth")"#,
        );
        let error = Preset::parse(&text, Path::new("g.ron")).unwrap_err().to_string();
        assert_eq!(
            error,
            r#"g.ron:3:56: field `rewards`: lists "ground_truth" twice"#
        );
    }

    #[test]
    fn value_errors_are_placed_at_the_value() {
        let text = GOOD.replace(r#""collect": 20"#, r#""collect": 0"#);
        let error = Preset::parse(&text, Path::new("g.ron")).unwrap_err().to_string();
        assert_eq!(
            error,
            r#"g.ron:6:44: field `episodes`: task "collect" has 0 episodes"#
        );
        let text = GOOD.replace("seeds: 2,", "seeds:\n  // none yet\n  0,");
        let error = Preset::parse(&text, Path::new("g.ron")).unwrap_err().to_string();
        assert_eq!(error, "g.ron:6:3: field `seeds`: must be at least 1");
        let text = GOOD.replace(r#""collect": 20"#, r#""collect": 20, "colect": 5"#);
        let error = Preset::parse(&text, Path::new("g.ron")).unwrap_err().to_string();
        assert_eq!(
            error,
            r#"g.ron:6:58: field `episodes`: names task "colect", which is not in `tasks` (avoid, collect)"#
        );
    }
}
