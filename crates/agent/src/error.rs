//! The agent's one error type: opaque, with an inspectable kind.

use std::fmt;
use std::path::PathBuf;

/// Everything that can go wrong in the agent. Match on [`Error::kind`].
#[derive(Debug)]
pub struct Error(Box<ErrorKind>);

/// What went wrong.
#[derive(Debug)]
#[non_exhaustive]
pub enum ErrorKind {
    /// A RON config could not be read or parsed. `origin` is the file (or name) it came from.
    ConfigSyntax {
        /// The file or name the text came from.
        origin: String,
        /// 1-based line of the error.
        line: usize,
        /// 1-based column of the error.
        column: usize,
        /// ron's message.
        message: String,
    },
    /// A config parsed but a field holds a value the agent cannot use.
    InvalidConfig {
        /// The field at fault, e.g. `epsilon.end`.
        field: &'static str,
        /// Why the value is rejected.
        message: String,
    },
    /// An input had the wrong size (observation, batch, checkpoint tensor).
    Shape {
        /// What was being checked, e.g. `observation`.
        what: String,
        /// The expected length.
        expected: usize,
        /// The length found.
        found: usize,
    },
    /// The environment's own error, from `reset` or `step`.
    Environment {
        /// `reset` or `step`.
        phase: &'static str,
        /// The environment's error.
        source: Box<dyn std::error::Error + Send + Sync + 'static>,
    },
    /// Reading or writing a file failed.
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// A checkpoint is missing a tensor or carries a malformed one.
    Checkpoint {
        /// The checkpoint file.
        path: PathBuf,
        /// What is wrong with it.
        message: String,
    },
    /// candle reported an error (reference implementation, checkpoints).
    Candle(candle_core::Error),
}

impl Error {
    /// What went wrong.
    pub fn kind(&self) -> &ErrorKind {
        &self.0
    }

    pub(crate) fn invalid(field: &'static str, message: impl Into<String>) -> Self {
        ErrorKind::InvalidConfig {
            field,
            message: message.into(),
        }
        .into()
    }

    pub(crate) fn shape(what: impl Into<String>, expected: usize, found: usize) -> Self {
        ErrorKind::Shape {
            what: what.into(),
            expected,
            found,
        }
        .into()
    }

    pub(crate) fn environment<E>(phase: &'static str, source: E) -> Self
    where
        E: std::error::Error + Send + Sync + 'static,
    {
        ErrorKind::Environment {
            phase,
            source: Box::new(source),
        }
        .into()
    }
}

impl From<ErrorKind> for Error {
    fn from(kind: ErrorKind) -> Self {
        Error(Box::new(kind))
    }
}

impl From<candle_core::Error> for Error {
    fn from(error: candle_core::Error) -> Self {
        ErrorKind::Candle(error).into()
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &*self.0 {
            ErrorKind::ConfigSyntax {
                origin,
                line,
                column,
                message,
            } => write!(f, "{origin}:{line}:{column}: agent config: {message}"),
            ErrorKind::InvalidConfig { field, message } => {
                write!(f, "agent config field `{field}`: {message}")
            }
            ErrorKind::Shape {
                what,
                expected,
                found,
            } => write!(f, "{what}: expected length {expected}, found {found}"),
            ErrorKind::Environment { phase, source } => {
                write!(f, "environment error during {phase}: {source}")
            }
            ErrorKind::Io { path, source } => write!(f, "{}: {source}", path.display()),
            ErrorKind::Checkpoint { path, message } => {
                write!(f, "{}: checkpoint: {message}", path.display())
            }
            ErrorKind::Candle(error) => write!(f, "candle: {error}"),
        }
    }
}

impl std::error::Error for Error {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match &*self.0 {
            ErrorKind::Environment { source, .. } => Some(source.as_ref()),
            ErrorKind::Io { source, .. } => Some(source),
            ErrorKind::Candle(error) => Some(error),
            _ => None,
        }
    }
}
