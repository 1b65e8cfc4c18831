//! Finding scenario files by name: `collect` means `scenarios/tasks/collect.ron`; a path to a `.ron` file
//! is taken as it is.

use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

/// The kinds of scenario file, each in its own folder under the scenarios directory.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// `tasks/`: a world, its observation and its actions (robobo-sim).
    Task,
    /// `rewards/`: a reward machine (reward-fsm).
    Reward,
    /// `agents/`: DQN settings (agent).
    Agent,
    /// `grids/`: a grid preset (this crate).
    Grid,
}

impl Kind {
    /// The folder under the scenarios directory.
    pub fn folder(self) -> &'static str {
        match self {
            Kind::Task => "tasks",
            Kind::Reward => "rewards",
            Kind::Agent => "agents",
            Kind::Grid => "grids",
        }
    }

    /// The word used in messages.
    pub fn noun(self) -> &'static str {
        match self {
            Kind::Task => "task",
            Kind::Reward => "reward",
            Kind::Agent => "agent",
            Kind::Grid => "preset",
        }
    }
}

/// The scenarios directory: where names are looked up.
#[derive(Debug, Clone)]
pub struct Scenarios {
    root: PathBuf,
}

impl Scenarios {
    /// Scenarios under `root` (usually `scenarios/` of the repository).
    pub fn new(root: impl Into<PathBuf>) -> Self {
        Self { root: root.into() }
    }

    /// The directory names are looked up in.
    pub fn root(&self) -> &Path {
        &self.root
    }

    /// The file that `name_or_path` means: a path ending in `.ron` (or, for a reward machine, `.txt`: the
    /// reference implementation's format) as it is (it must exist), otherwise
    /// `<root>/<kind folder>/<name>.ron`. An unknown name is an error listing the known ones.
    pub fn resolve(&self, kind: Kind, name_or_path: &str) -> Result<PathBuf> {
        // A reward machine may also be a file in the reference implementation's text format.
        let reference_machine = kind == Kind::Reward && name_or_path.ends_with(".txt");
        if name_or_path.ends_with(".ron") || reference_machine {
            let path = PathBuf::from(name_or_path);
            return if path.is_file() {
                Ok(path)
            } else {
                Err(Error::io(
                    path,
                    std::io::Error::from(std::io::ErrorKind::NotFound),
                ))
            };
        }
        let path = self.root.join(kind.folder()).join(format!("{name_or_path}.ron"));
        if path.is_file() {
            Ok(path)
        } else {
            Err(Error::UnknownName {
                kind: kind.noun(),
                name: name_or_path.to_string(),
                known: self.names(kind).join(", "),
            })
        }
    }

    /// The names of the files of `kind`, sorted.
    pub fn names(&self, kind: Kind) -> Vec<String> {
        let mut names: Vec<String> = std::fs::read_dir(self.root.join(kind.folder()))
            .into_iter()
            .flatten()
            .flatten()
            .filter_map(|entry| {
                let path = entry.path();
                (path.extension()? == "ron").then(|| path.file_stem()?.to_str().map(str::to_string))?
            })
            .collect();
        names.sort();
        names
    }
}

/// The name a file is known by in results: its stem (`scenarios/tasks/collect.ron` -> `collect`).
pub fn stem(path: &Path) -> String {
    path.file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("unnamed")
        .to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_reward_machine_may_be_a_reference_txt_file() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR"));
        let scenarios = Scenarios::new(root.join("scenarios"));
        let txt = root.join("crates/reward-fsm/tests/reference/office/t1.txt");
        let txt = txt.to_str().unwrap();
        let path = scenarios.resolve(Kind::Reward, txt).unwrap();
        let machine = reward_fsm::Machine::from_path(&path).unwrap();
        assert_eq!(machine.phase_names().collect::<Vec<_>>(), ["u0", "u1"]);
        // Only reward machines have a second format: a task named by a .txt path is a name.
        assert!(matches!(
            scenarios.resolve(Kind::Task, txt),
            Err(Error::UnknownName { .. })
        ));
    }
}
