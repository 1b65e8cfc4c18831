//! The runner's error type: what went wrong, naming the file, the field, or the valid choices.

use std::path::PathBuf;

/// An error of the experiment runner. Its message says what is wrong and, where it can, what would be right.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A file could not be read or written.
    #[error("{path}: {cause}")]
    Io {
        /// The file or directory.
        path: PathBuf,
        /// What the operating system said.
        cause: std::io::Error,
    },
    /// A RON file of the runner (a grid preset) does not parse or is invalid.
    #[error("{path}:{line}:{column}: {message}")]
    File {
        /// The file.
        path: PathBuf,
        /// 1-based line of the fault.
        line: usize,
        /// 1-based column of the fault.
        column: usize,
        /// What is wrong, naming the field at fault.
        message: String,
    },
    /// Something about the combination of files or options is wrong (e.g. a machine needs a signal the task
    /// does not provide).
    #[error("{0}")]
    Invalid(String),
    /// An error of the simulator, with the context of the run.
    #[error("{context}: {cause}")]
    Sim {
        /// Which run or file.
        context: String,
        /// The simulator's error.
        cause: robobo_sim::SimError,
    },
    /// An error of a reward machine, with the context of the run.
    #[error("{context}: {cause}")]
    Machine {
        /// Which run or file.
        context: String,
        /// The machine's error.
        cause: reward_fsm::Error,
    },
    /// A scenario could not be found or composed (an unknown name, a machine that does not fit a task).
    #[error(transparent)]
    Compose(#[from] robobo_compose::Error),
    /// The report could not be written.
    #[error(transparent)]
    Report(#[from] robobo_report::ReportError),
    /// An output file could not be written.
    #[error(transparent)]
    Output(#[from] atomic_files::FileError),
    /// A table could not be serialised as CSV.
    #[error("writing a CSV table: {0}")]
    Csv(#[from] csv::Error),
    /// An error of the learner, with the context of the run.
    #[error("{context}: {cause}")]
    Agent {
        /// Which run or file.
        context: String,
        /// The agent's error.
        cause: agent::Error,
    },
}

/// The runner's result type.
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

/// Reads a scenario file (task, machine, agent, preset) as UTF-8 text (see [`robobo_compose::read_text`]).
pub fn read_text(path: &std::path::Path) -> Result<String> {
    Ok(robobo_compose::read_text(path)?)
}
