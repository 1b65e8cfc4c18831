//! The report's error: an opaque [`ReportError`] with an inspectable [`ReportErrorKind`].

use std::fmt;
use std::path::PathBuf;

/// An error while building or writing a report. Its message names the file, run or field at fault;
/// [`ReportError::kind`] gives the details to code that wants to react to them.
#[derive(Debug)]
pub struct ReportError(Box<ReportErrorKind>);

/// What went wrong while building or writing a report.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ReportErrorKind {
    /// A file-system operation failed.
    #[error("{}: {operation} failed: {source}", path.display())]
    Io {
        /// The file or directory operated on.
        path: PathBuf,
        /// What was being done, e.g. `"rename the temporary file into place"`.
        operation: &'static str,
        /// The operating system's error.
        source: std::io::Error,
    },
    /// There were no runs to report on.
    #[error("no finished runs to report on")]
    NoRuns,
    /// A run's data cannot be reported: a non-finite value, an unusable name, a metric name that differs
    /// from the other runs of its task.
    #[error("run {task}/{reward}/seed {seed}: field `{field}`: {reason}")]
    InvalidRun {
        /// The run's task.
        task: String,
        /// The run's reward function.
        reward: String,
        /// The run's seed.
        seed: u64,
        /// The field at fault, e.g. `"final_metric"` or `"per_episode[12]"`.
        field: String,
        /// Why the value is unusable.
        reason: String,
    },
    /// Two runs have the same task, reward function and seed.
    #[error("run {task}/{reward}/seed {seed} appears twice (merged shards that overlap?)")]
    DuplicateRun {
        /// The task.
        task: String,
        /// The reward function.
        reward: String,
        /// The seed.
        seed: u64,
    },
    /// Drawing a plot failed.
    #[error("{}: drawing the plot failed: {message}", path.display())]
    Plot {
        /// The image being drawn.
        path: PathBuf,
        /// The plotting library's message.
        message: String,
    },
    /// Encoding an image as PNG failed.
    #[error("{}: encoding the PNG failed: {message}", path.display())]
    Encode {
        /// The image being encoded.
        path: PathBuf,
        /// The encoder's message.
        message: String,
    },
    /// Serialising a table as CSV failed.
    #[error("{}: writing the table failed: {message}", path.display())]
    Table {
        /// The table being written.
        path: PathBuf,
        /// The CSV writer's message.
        message: String,
    },
    /// The embedded font could not be loaded (a corrupt build).
    #[error("the embedded plot font (robobo-report's assets/fonts/DejaVuSans.ttf) could not be parsed")]
    Font,
    /// An image to show on the HTML page is missing or lies outside the report directory, so a relative
    /// link to it would not work.
    #[error("{}: cannot be shown in the report in {}: {reason}", path.display(), dir.display())]
    ImageNotInReport {
        /// The image.
        path: PathBuf,
        /// The report directory.
        dir: PathBuf,
        /// `"the file does not exist"` or `"the file lies outside the report directory"`.
        reason: &'static str,
    },
}

impl ReportError {
    /// What went wrong.
    pub fn kind(&self) -> &ReportErrorKind {
        &self.0
    }

    /// The error's kind, by value.
    pub fn into_kind(self) -> ReportErrorKind {
        *self.0
    }
}

impl From<atomic_files::FileError> for ReportError {
    fn from(e: atomic_files::FileError) -> Self {
        ReportErrorKind::Io {
            path: e.path,
            operation: e.operation,
            source: e.source,
        }
        .into()
    }
}

impl From<ReportErrorKind> for ReportError {
    fn from(kind: ReportErrorKind) -> Self {
        ReportError(Box::new(kind))
    }
}

impl fmt::Display for ReportError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        self.0.fmt(f)
    }
}

impl std::error::Error for ReportError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        std::error::Error::source(&*self.0)
    }
}
