//! The crate's one error type: opaque, with an inspectable [`ErrorKind`].

use std::fmt;
use std::path::PathBuf;

/// An error from loading a task or stepping an environment.
///
/// The message names the file, line and column and the field at fault where there is one, e.g.
/// `scenarios/tasks/collect.ron:14:5: field `time_limit`: must be at least 1 (got 0)`.
#[derive(Debug)]
pub struct SimError(Box<ErrorKind>);

/// What went wrong; see [`SimError::kind`].
#[derive(Debug)]
#[non_exhaustive]
pub enum ErrorKind {
    /// A task file could not be read.
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// A task file is not valid RON for the task schema (syntax, unknown field, wrong type).
    Parse {
        /// The file or origin name given to [`crate::Task::from_ron_str`].
        origin: String,
        /// 1-based line.
        line: usize,
        /// 1-based column.
        column: usize,
        /// ron's description.
        message: String,
    },
    /// A task file parses but a value is out of range or inconsistent.
    Invalid {
        /// The file or origin name.
        origin: String,
        /// 1-based line of the field's key (of the file's start when it cannot be found); 0 for a task
        /// built in code, which has no file ([`crate::Task::validate`]).
        line: usize,
        /// 1-based column of the field's key; 0 for a task built in code.
        column: usize,
        /// The field's path, e.g. `camera.width`.
        field: String,
        /// What is wrong and what is allowed.
        message: String,
    },
    /// [`crate::Env::step`] was given an action index outside `0..num_actions`.
    ActionOutOfRange {
        /// The action given.
        action: usize,
        /// The number of actions of the task.
        num_actions: usize,
    },
    /// [`crate::Env::step`] was called after the episode ended (terminated or truncated) without a reset.
    EpisodeOver,
    /// A [`crate::VecEnv`] was given a number of actions or seeds unlike its number of environments.
    BatchSize {
        /// What was given.
        given: usize,
        /// The number of environments.
        expected: usize,
    },
    /// [`crate::VecEnv::reset_one`] was given an index past the last environment.
    NoSuchEnv {
        /// The index given.
        index: usize,
        /// The number of environments.
        count: usize,
    },
    /// [`crate::check_env`] found the environment misbehaving.
    Check {
        /// The task's name.
        task: String,
        /// What failed.
        message: String,
    },
    /// An image could not be encoded or written.
    Image {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        message: String,
    },
}

impl SimError {
    /// What went wrong.
    pub fn kind(&self) -> &ErrorKind {
        &self.0
    }

    pub(crate) fn new(kind: ErrorKind) -> Self {
        Self(Box::new(kind))
    }

    /// An [`ErrorKind::Invalid`] located at the key `field`'s last segment in `source`.
    pub(crate) fn invalid(origin: &str, source: &str, field: &str, message: impl Into<String>) -> Self {
        let (line, column) = locate_key(source, field);
        Self::new(ErrorKind::Invalid {
            origin: origin.to_owned(),
            line,
            column,
            field: field.to_owned(),
            message: message.into(),
        })
    }

    /// An [`ErrorKind::Invalid`] of a task built in code: no file, so no position (line and column 0).
    pub(crate) fn invalid_in_code(origin: &str, field: &str, message: impl Into<String>) -> Self {
        Self::new(ErrorKind::Invalid {
            origin: origin.to_owned(),
            line: 0,
            column: 0,
            field: field.to_owned(),
            message: message.into(),
        })
    }
}

/// Line and column (1-based) of the first `key:` for the last segment of a dotted field path whose
/// earlier segments appear before it; (1, 1) when it cannot be found.
fn locate_key(source: &str, field: &str) -> (usize, usize) {
    let mut from = 0;
    for segment in field.split('.') {
        let name = segment.split('[').next().unwrap_or(segment);
        match find_key(&source[from..], name) {
            Some(offset) => from += offset,
            None => break,
        }
    }
    let before = &source[..from];
    let line = before.matches('\n').count() + 1;
    let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, column)
}

/// Byte offset of `name` used as a key (`name` followed by optional spaces and `:`), outside comments.
fn find_key(source: &str, name: &str) -> Option<usize> {
    let mut search = 0;
    while let Some(found) = source[search..].find(name) {
        let at = search + found;
        let line_start = source[..at].rfind('\n').map_or(0, |i| i + 1);
        let in_comment = source[line_start..at].contains("//");
        let boundary_before = source[..at]
            .chars()
            .next_back()
            .is_none_or(|c| !(c.is_alphanumeric() || c == '_'));
        let rest = source[at + name.len()..].trim_start_matches([' ', '\t']);
        if boundary_before && !in_comment && rest.starts_with(':') {
            return Some(at);
        }
        search = at + name.len();
    }
    None
}

impl fmt::Display for SimError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &*self.0 {
            ErrorKind::Io { path, source } => write!(f, "{}: cannot read: {source}", path.display()),
            ErrorKind::Parse {
                origin,
                line,
                column,
                message,
            } => write!(f, "{origin}:{line}:{column}: {message}"),
            ErrorKind::Invalid {
                origin,
                line,
                column,
                field,
                message,
            } if *line == 0 => write!(f, "{origin}: field `{field}`: {message}"),
            ErrorKind::Invalid {
                origin,
                line,
                column,
                field,
                message,
            } => write!(f, "{origin}:{line}:{column}: field `{field}`: {message}"),
            ErrorKind::ActionOutOfRange { action, num_actions } => write!(
                f,
                "action {action} is out of range: this task has {num_actions} actions (0..{num_actions})"
            ),
            ErrorKind::EpisodeOver => {
                write!(f, "step after the episode ended: call reset(seed) first")
            }
            ErrorKind::BatchSize { given, expected } => {
                write!(f, "{given} values given for {expected} environments")
            }
            ErrorKind::NoSuchEnv { index, count } => {
                write!(f, "no environment {index}: there are {count} (0..{count})")
            }
            ErrorKind::Check { task, message } => write!(f, "check_env({task}): {message}"),
            ErrorKind::Image { path, message } => {
                write!(f, "{}: cannot write image: {message}", path.display())
            }
        }
    }
}

impl std::error::Error for SimError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match &*self.0 {
            ErrorKind::Io { source, .. } => Some(source),
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn locates_nested_keys_after_their_parents() {
        let src = "(\n  name: \"x\",\n  camera: (\n    // width: 1\n    width: 0,\n  ),\n)";
        assert_eq!(locate_key(src, "camera.width"), (5, 5));
        assert_eq!(locate_key(src, "name"), (2, 3));
        assert_eq!(locate_key(src, "missing"), (1, 1));
    }
}
