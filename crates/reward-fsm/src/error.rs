//! Errors and warnings. Load errors name the file, line and column and the phase, rule or term at fault.

use std::fmt;

use ron_locate::Position;

/// A machine that could not be loaded, compiled or bound.
///
/// Its message reads `file:line:column: context: what is wrong`, e.g.
/// `push.ron:40:30: phase "carry", transition "goal_seen": unknown phase "delivr" (phases: centre, approach, carry, deliver)`.
#[derive(Debug, Clone, PartialEq)]
pub struct Error(Box<ErrorInner>);

#[derive(Debug, Clone, PartialEq)]
struct ErrorInner {
    kind: ErrorKind,
    origin: String,
    position: Option<Position>,
    context: Option<String>,
    message: String,
}

/// What kind of mistake an [`Error`] reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum ErrorKind {
    /// The file could not be read.
    Io,
    /// The RON is malformed (or has the wrong shape: a list where a string belongs, an unknown variant).
    RonSyntax,
    /// A struct has a field the format does not know.
    UnknownField,
    /// A required field is missing.
    MissingField,
    /// A name (signal, phase, term within a phase, rule, terminal) or a field is given twice.
    DuplicateName,
    /// A name refers to a phase that does not exist.
    UnknownPhase,
    /// The machine names no initial phase, or has no phase at all.
    NoInitialPhase,
    /// An expression reads a signal that is not declared.
    UnknownSignal,
    /// An expression calls a function that does not exist, or with the wrong number of arguments.
    UnknownFunction,
    /// A number is used where a boolean belongs, or the reverse.
    TypeMismatch,
    /// An expression does not parse.
    ExpressionSyntax,
    /// A constant (a literal, a weight, a bonus, a folded subexpression) is NaN or infinite.
    NonFiniteConstant,
    /// An expression divides by a constant zero.
    DivisionByZero,
    /// A value is out of its range: dwell 0, an empty `from`, a rule from a phase to itself, a reserved
    /// or malformed signal name, an `ema` weight outside (0, 1], a `clamp` with lo > hi.
    InvalidValue,
    /// The environment does not provide a signal the machine declares (at bind time).
    MissingSignal,
    /// The discount factor given to bind is outside [0, 1].
    InvalidGamma,
    /// The file is not plain UTF-8 text (an invalid byte, or a byte-order mark).
    Encoding,
    /// A line of a reward machine in the reference's text format (`.txt`) is malformed.
    ReferenceSyntax,
    /// A reference-format transition names a reward function that cannot be imported.
    UnknownRewardFunction,
    /// The signal names given to bind list one name twice (at bind time).
    DuplicateSignal,
}

impl Error {
    pub(crate) fn new(
        kind: ErrorKind,
        origin: &str,
        position: Option<Position>,
        context: Option<String>,
        message: impl Into<String>,
    ) -> Self {
        Error(Box::new(ErrorInner {
            kind,
            origin: origin.to_string(),
            position,
            context,
            message: message.into(),
        }))
    }

    /// What kind of mistake this is.
    pub fn kind(&self) -> ErrorKind {
        self.0.kind
    }

    /// The file (or the origin name given to [`crate::Machine::from_ron_str`]).
    pub fn origin(&self) -> &str {
        &self.0.origin
    }

    /// The 1-based line, when the error has a place in the file.
    pub fn line(&self) -> Option<usize> {
        self.0.position.map(|p| p.line)
    }

    /// The 1-based column (in characters), when the error has a place in the file.
    pub fn column(&self) -> Option<usize> {
        self.0.position.map(|p| p.column)
    }

    /// The phase, rule, term or signal at fault, e.g. `phase "carry", term "holding"`.
    pub fn context(&self) -> Option<&str> {
        self.0.context.as_deref()
    }

    /// What is wrong, without the place.
    pub fn message(&self) -> &str {
        &self.0.message
    }
}

fn write_place(
    f: &mut fmt::Formatter<'_>,
    origin: &str,
    position: Option<Position>,
    context: Option<&str>,
) -> fmt::Result {
    write!(f, "{origin}")?;
    if let Some(p) = position {
        write!(f, ":{}:{}", p.line, p.column)?;
    }
    write!(f, ": ")?;
    if let Some(context) = context {
        write!(f, "{context}: ")?;
    }
    Ok(())
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write_place(f, &self.0.origin, self.0.position, self.0.context.as_deref())?;
        write!(f, "{}", self.0.message)
    }
}

impl std::error::Error for Error {}

/// What kind of doubt a [`Warning`] raises.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum WarningKind {
    /// No chain of rules leads from the initial phase to this phase.
    UnreachablePhase,
    /// An earlier rule of the same phase always fires first, so this one never does.
    ShadowedRule,
    /// The rule's guard is constantly false.
    NeverFires,
}

/// Something suspicious in a machine that still loads. Printed like an [`Error`].
#[derive(Debug, Clone, PartialEq)]
pub struct Warning {
    kind: WarningKind,
    origin: String,
    position: Option<Position>,
    context: String,
    message: String,
}

impl Warning {
    pub(crate) fn new(
        kind: WarningKind,
        origin: &str,
        position: Option<Position>,
        context: String,
        message: String,
    ) -> Self {
        Warning {
            kind,
            origin: origin.to_string(),
            position,
            context,
            message,
        }
    }

    /// What kind of doubt this is.
    pub fn kind(&self) -> WarningKind {
        self.kind
    }

    /// What is suspicious, without the place.
    pub fn message(&self) -> &str {
        &self.message
    }
}

impl fmt::Display for Warning {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write_place(f, &self.origin, self.position, Some(&self.context))?;
        write!(f, "warning: {}", self.message)
    }
}

/// A step that could not be evaluated.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum StepError {
    /// A signal the machine reads is NaN or infinite.
    #[error("signal `{name}` is {value}, not a finite number")]
    NonFiniteSignal {
        /// The signal's name.
        name: String,
        /// Its value.
        value: f64,
    },
    /// The signal slice does not have the length of the names given to bind.
    #[error("expected {expected} signal values (the names given to bind), found {found}")]
    SignalCount {
        /// The number of names given to bind.
        expected: usize,
        /// The length of the slice given to step.
        found: usize,
    },
    /// The episode has ended (a terminal condition fired): call `reset` first.
    #[error("the episode has ended (terminal `{terminal}`): call reset before stepping again")]
    EpisodeOver {
        /// The terminal condition that ended it.
        terminal: String,
    },
    /// The reward overflowed to infinity (or NaN) with finite signals.
    #[error("the reward of {part} is not finite ({value})")]
    NonFiniteReward {
        /// Which part of the reward: a term, a potential, a bonus.
        part: String,
        /// Its value.
        value: f64,
    },
    /// A phase index (given to `set_phase` or `counterfactual`) is not a phase of the machine.
    #[error("there is no phase {phase} (the machine has {phases} phases)")]
    NoSuchPhase {
        /// The index given.
        phase: usize,
        /// The number of phases.
        phases: usize,
    },
    /// The slice given to `phase_one_hot` or `evaluate_from_every_phase` has the wrong length.
    #[error("expected a slice of {expected} entries (one per phase), found {found}")]
    PhaseSliceLength {
        /// The number of phases.
        expected: usize,
        /// The slice's length.
        found: usize,
    },
}
