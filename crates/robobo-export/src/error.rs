//! The one error type of an export.

use std::path::PathBuf;

/// Why a run could not be exported.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A file of the run could not be read, or one of the bundle written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// A file of the run does not parse; `line` and `column` are 1-based (0 when the format gives none).
    #[error("{}:{line}:{column}: {message}", path.display())]
    File {
        /// The file.
        path: PathBuf,
        /// Its line.
        line: usize,
        /// Its column.
        column: usize,
        /// What is wrong there.
        message: String,
    },
    /// The run's policy cannot act from the course interface: `field` names what is at fault.
    #[error("run {run}: cannot export: {field}: {message}")]
    NotDeployable {
        /// The run's id.
        run: String,
        /// The field or part at fault, e.g. `deployable`, `observation`, `machine rule in_pusher`.
        field: String,
        /// Why, and what to do.
        message: String,
    },
    /// The checkpoint does not hold what the run's configuration says.
    #[error("{}: {message}", path.display())]
    Checkpoint {
        /// The checkpoint's file.
        path: PathBuf,
        /// What does not match.
        message: String,
    },
}

impl Error {
    pub(crate) fn io(path: impl Into<PathBuf>) -> impl FnOnce(std::io::Error) -> Error {
        let path = path.into();
        move |source| Error::Io { path, source }
    }
}
