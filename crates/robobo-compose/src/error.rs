//! The composition's error type: what went wrong, naming the file, the field, or the valid choices.

use std::path::PathBuf;

/// An error of the composition: a scenario name or file that cannot be used, a machine that cannot be
/// bound to a task, or a step that the simulator or the machine refused. Its message says what is wrong
/// and, where it can, what would be right.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A file could not be read.
    #[error("{path}: {cause}")]
    Io {
        /// The file or directory.
        path: PathBuf,
        /// What the operating system said.
        cause: std::io::Error,
    },
    /// A scenario file is not valid text.
    #[error("{path}:{line}:{column}: {message}")]
    File {
        /// The file.
        path: PathBuf,
        /// 1-based line of the fault.
        line: usize,
        /// 1-based column of the fault.
        column: usize,
        /// What is wrong.
        message: String,
    },
    /// A name (task, reward, agent, preset) that names no file, with the names that do.
    #[error("unknown {kind} {name:?} (known: {known}); or give a path to a .ron file")]
    UnknownName {
        /// What kind of thing was named: "task", "reward", "agent", "preset".
        kind: &'static str,
        /// The name given.
        name: String,
        /// The valid names, comma-separated.
        known: String,
    },
    /// The combination asked for cannot be built (e.g. counterfactual experience without the phase
    /// observed).
    #[error("{0}")]
    Invalid(String),
    /// The simulator refused a task, with the task's file.
    #[error("{context}: {cause}")]
    Sim {
        /// Which task file.
        context: String,
        /// The simulator's error.
        cause: robobo_sim::SimError,
    },
    /// A reward machine could not be bound to a task (a signal it reads that the task lacks).
    #[error("{context}: {cause}")]
    Machine {
        /// Which machine and task.
        context: String,
        /// The machine's error.
        cause: reward_fsm::Error,
    },
    /// A built-in scenario file could not be written out.
    #[error(transparent)]
    Output(#[from] atomic_files::FileError),
    /// The simulator refused a step (e.g. an action out of range).
    #[error("simulator: {0}")]
    Step(#[from] robobo_sim::SimError),
    /// The reward machine refused a step's signals (e.g. a non-finite signal, named in the message).
    #[error("reward machine: {0}")]
    MachineStep(#[from] reward_fsm::StepError),
    /// A counterfactual experience did not have the observation's length.
    #[error("counterfactual experience: {0}")]
    Counterfactual(#[from] rl_env::ShapeError),
}

/// The composition's result type.
pub type Result<T, E = Error> = std::result::Result<T, E>;

impl Error {
    /// An I/O error on `path`.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Self::Io {
            path: path.into(),
            cause: source,
        }
    }
}

/// Reads a scenario file (task, machine, agent, preset) as UTF-8 text: an unreadable file is an
/// [`Error::Io`], one that is not UTF-8 an [`Error::File`] at its first invalid byte.
pub fn read_text(path: &std::path::Path) -> Result<String> {
    ron_locate::read_to_string(path).map_err(|e| match e {
        ron_locate::ReadError::Io(cause) => Error::io(path, cause),
        ron_locate::ReadError::NotUtf8(at) => Error::File {
            path: path.to_path_buf(),
            line: at.line,
            column: at.column,
            message: e.to_string(),
        },
    })
}
