//! Finding scenario files by name: `collect` means `scenarios/tasks/collect.ron`; a path to a `.ron` file
//! is taken as it is.
//!
//! The repository's `scenarios/` directory is embedded in the binary at build time (and so in the Python
//! wheel), so names resolve from any directory: a name is looked up in the local scenarios directory
//! first (a local file overrides the built-in one of the same name), then among the built-in files.
//! A built-in file is handed out as a real file, written once (atomically) into a directory of the
//! system's temporary directory named after the crate version and a hash of all built-in files, so the
//! loaders (which read paths and name them in their errors) stay as they are.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use include_dir::{Dir, include_dir};
use sha2::{Digest, Sha256};

use crate::error::{Error, Result};

/// The repository's `scenarios/` directory, embedded at build time.
static BUILT_IN: Dir<'static> = include_dir!("$CARGO_MANIFEST_DIR/../../scenarios");

/// The kinds of scenario file, each in its own folder under the scenarios directory.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// `tasks/`: a world, its observation and its actions (robobo-sim).
    Task,
    /// `rewards/`: a reward machine (reward-fsm).
    Reward,
    /// `agents/`: DQN settings (agent).
    Agent,
    /// `grids/`: a grid preset (`robobo-runner`).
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
        let relative = Path::new(kind.folder()).join(format!("{name_or_path}.ron"));
        let path = self.root.join(&relative);
        if path.is_file() {
            return Ok(path);
        }
        if let Some(file) = BUILT_IN.get_file(&relative) {
            return materialise(&relative, file.contents());
        }
        Err(Error::UnknownName {
            kind: kind.noun(),
            name: name_or_path.to_string(),
            known: self.names(kind).join(", "),
        })
    }

    /// The names of the files of `kind`, sorted: the local directory's and the built-in ones.
    pub fn names(&self, kind: Kind) -> Vec<String> {
        let ron_stem = |path: &Path| {
            (path.extension()? == "ron").then(|| path.file_stem()?.to_str().map(str::to_string))?
        };
        let mut names: Vec<String> = std::fs::read_dir(self.root.join(kind.folder()))
            .into_iter()
            .flatten()
            .flatten()
            .filter_map(|entry| ron_stem(&entry.path()))
            .chain(
                BUILT_IN
                    .get_dir(kind.folder())
                    .into_iter()
                    .flat_map(|dir| dir.files())
                    .filter_map(|file| ron_stem(file.path())),
            )
            .collect();
        names.sort();
        names.dedup();
        names
    }
}

/// The directory the built-in files are written to: `<temp>/robobo-lab-scenarios-<version>-<hash>`,
/// the hash over every built-in file's path and contents, so two builds with different files never share
/// one.
fn built_in_dir() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let mut hash = Sha256::new();
        let mut stack = vec![&BUILT_IN];
        while let Some(dir) = stack.pop() {
            for file in dir.files() {
                hash.update(file.path().to_string_lossy().as_bytes());
                hash.update([0]);
                hash.update(file.contents());
                hash.update([0]);
            }
            stack.extend(dir.dirs());
        }
        let digest = hash.finalize();
        let hex: String = digest[..8].iter().map(|b| format!("{b:02x}")).collect();
        std::env::temp_dir().join(format!(
            "robobo-lab-scenarios-{}-{hex}",
            env!("CARGO_PKG_VERSION")
        ))
    })
}

/// Writes the built-in file `relative` under [`built_in_dir`] unless it is already there with the same
/// contents, and returns its path.
fn materialise(relative: &Path, contents: &[u8]) -> Result<PathBuf> {
    let path = built_in_dir().join(relative);
    if std::fs::read(&path).is_ok_and(|existing| existing == contents) {
        return Ok(path);
    }
    if let Some(parent) = path.parent() {
        std::fs::create_dir_all(parent).map_err(|e| Error::io(parent, e))?;
    }
    atomic_files::write(&path, contents)?;
    Ok(path)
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
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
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

    #[test]
    fn names_resolve_to_the_built_in_files_without_a_scenarios_directory() {
        let empty = tempfile::tempdir().unwrap();
        let scenarios = Scenarios::new(empty.path().join("scenarios"));
        let path = scenarios.resolve(Kind::Task, "collect").unwrap();
        let repo = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/tasks/collect.ron");
        assert_eq!(std::fs::read(&path).unwrap(), std::fs::read(&repo).unwrap());
        // Nested names too, and the listing of an unknown name shows the built-in names.
        assert!(scenarios.resolve(Kind::Reward, "seed001/touch_any").is_ok());
        let unknown = scenarios.resolve(Kind::Grid, "quik").unwrap_err().to_string();
        assert!(
            unknown.contains("known: deploy, deploy-smoke, paper, quick, smoke"),
            "{unknown}"
        );
        // A local file overrides the built-in one of the same name.
        let tasks = empty.path().join("scenarios/tasks");
        std::fs::create_dir_all(&tasks).unwrap();
        std::fs::write(tasks.join("collect.ron"), "local").unwrap();
        assert_eq!(
            scenarios.resolve(Kind::Task, "collect").unwrap(),
            tasks.join("collect.ron")
        );
    }
}
