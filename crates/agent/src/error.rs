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
        /// The field at fault, e.g. `epsilon.end` or `conv_layers[1].kernel`.
        field: String,
        /// Why the value is rejected.
        message: String,
        /// Where the value is in its file; `None` for a config built in code (see
        /// [`Error::at_value_in`]).
        location: Option<Location>,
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

/// A place in a config file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Location {
    /// The file (or the name it was given as).
    pub origin: String,
    /// 1-based line.
    pub line: usize,
    /// 1-based column, in characters.
    pub column: usize,
}

impl Error {
    /// What went wrong.
    pub fn kind(&self) -> &ErrorKind {
        &self.0
    }

    pub(crate) fn invalid(field: impl Into<String>, message: impl Into<String>) -> Self {
        ErrorKind::InvalidConfig {
            field: field.into(),
            message: message.into(),
            location: None,
        }
        .into()
    }

    /// The same [`ErrorKind::InvalidConfig`] for another field (other errors unchanged).
    pub(crate) fn in_field(self, field: String) -> Self {
        match *self.0 {
            ErrorKind::InvalidConfig {
                message, location, ..
            } => ErrorKind::InvalidConfig {
                field,
                message,
                location,
            }
            .into(),
            kind => Error(Box::new(kind)),
        }
    }

    /// Places an [`ErrorKind::InvalidConfig`] without a location at its field's value in `src`, the
    /// text of the config file `origin` (the file's first token when the field is not written, i.e. at
    /// its default). Other errors are returned as they are. [`crate::DqnConfig::from_ron_str`] does this
    /// for [`crate::DqnConfig::validate`]; call it for the errors of a later check of a config read from
    /// a file, e.g. [`crate::DqnConfig::check_image`].
    pub fn at_value_in(self, origin: &str, src: &str) -> Self {
        match *self.0 {
            ErrorKind::InvalidConfig {
                field,
                message,
                location: None,
            } => {
                let at = ron_locate::value(src, &field);
                ErrorKind::InvalidConfig {
                    field,
                    message,
                    location: Some(Location {
                        origin: origin.to_string(),
                        line: at.line,
                        column: at.column,
                    }),
                }
                .into()
            }
            kind => Error(Box::new(kind)),
        }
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

impl From<rl_env::ShapeError> for Error {
    fn from(error: rl_env::ShapeError) -> Self {
        Error::shape(error.what, error.expected, error.found)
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
            ErrorKind::InvalidConfig {
                field,
                message,
                location,
            } => {
                if let Some(at) = location {
                    write!(f, "{}:{}:{}: ", at.origin, at.line, at.column)?;
                }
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
