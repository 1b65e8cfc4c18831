//! The one error type of the crate.

use std::fmt::Write as _;
use std::time::Duration;

/// Why no machine was inferred, or why it cannot be written in the reference's text format.
///
/// Episodes and steps are numbered from 0, as indices into the slices given to [`crate::infer`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// No episode has a step.
    #[error("{}", empty_message(*episodes))]
    EmptyInput {
        /// How many episodes were given (all of them empty).
        episodes: usize,
    },
    /// A step names a label that is not in the list of label names.
    #[error(
        "episode {episode}, step {step}: unknown label \"{label}\" (labels: {})",
        quoted(labels)
    )]
    UnknownLabel {
        /// The episode.
        episode: usize,
        /// The step within it.
        step: usize,
        /// The label the step names.
        label: String,
        /// The label names given.
        labels: Vec<String>,
    },
    /// The list of label names has a name twice.
    #[error("label \"{label}\" is listed twice (labels: {})", quoted(labels))]
    DuplicateLabel {
        /// The name listed twice.
        label: String,
        /// The label names given.
        labels: Vec<String>,
    },
    /// A label name cannot be a signal of a machine.
    #[error(
        "label \"{label}\" cannot name a signal of a machine: a label name is an identifier (ASCII letters, \
         digits, `_`, not starting with a digit) other than episode_step, steps_in_phase, true and false"
    )]
    InvalidLabelName {
        /// The name.
        label: String,
    },
    /// More label names than a label set can hold.
    #[error("{count} labels given; at most {max} are supported (a label set is one 64-bit word)")]
    TooManyLabels {
        /// How many were given.
        count: usize,
        /// The most supported.
        max: usize,
    },
    /// A step's reward is NaN or infinite.
    #[error("episode {episode}, step {step}: the reward {reward} is not a finite number")]
    NonFiniteReward {
        /// The episode.
        episode: usize,
        /// The step within it.
        step: usize,
        /// The reward.
        reward: f64,
    },
    /// A step that is not the episode's last one is marked terminated.
    #[error(
        "episode {episode}, step {step}: the step is marked terminated but the episode goes on to {len} steps \
         (only an episode's last step can be terminated)"
    )]
    TerminatedBeforeEnd {
        /// The episode.
        episode: usize,
        /// The step marked terminated.
        step: usize,
        /// The episode's length.
        len: usize,
    },
    /// Two episodes see the same label sets from their start up to a step and disagree on that step's
    /// reward (beyond the tolerance) or on whether it ended the episode: no machine explains both.
    #[error("{}", inconsistent_message(self))]
    Inconsistent {
        /// The earlier episode.
        first: usize,
        /// The later episode.
        second: usize,
        /// The step on which they disagree (the same index in both).
        step: usize,
        /// The earlier episode's reward on that step.
        first_reward: f64,
        /// The later episode's reward on that step.
        second_reward: f64,
        /// Whether the earlier episode was terminated on that step.
        first_terminated: bool,
        /// Whether the later episode was terminated on that step.
        second_terminated: bool,
    },
    /// Every size up to the bound was tried and none explains the episodes.
    #[error("{}", bound_message(*max_states))]
    StateBound {
        /// The bound, the largest size tried.
        max_states: usize,
    },
    /// The time limit ran out while a size was being tried.
    #[error("the time limit of {} ran out while trying {}{}", seconds(*limit), states(*tried), proven(*tried))]
    TimeLimit {
        /// The limit.
        limit: Duration,
        /// The size being tried when it ran out, the largest size tried; every smaller one is
        /// unsatisfiable.
        tried: usize,
    },
    /// The conflict limit ran out while a size was being tried.
    #[error("the limit of {limit} solver conflicts ran out while trying {}{}", states(*tried), proven(*tried))]
    ConflictLimit {
        /// The limit, over all the sizes tried.
        limit: u64,
        /// The size being tried when it ran out, the largest size tried; every smaller one is
        /// unsatisfiable.
        tried: usize,
    },
    /// An option is out of its range.
    #[error("invalid option: {message}")]
    InvalidOption {
        /// What is wrong.
        message: String,
    },
    /// The inferred machine cannot be written in the reference's text format.
    #[error("the machine cannot be written in the reference's text format: {reason}")]
    NotReferenceFormat {
        /// Why not.
        reason: String,
    },
    /// A machine given to [`crate::first_difference`] does not bind to the labels.
    #[error(transparent)]
    Machine(#[from] reward_fsm::Error),
    /// A machine given to [`crate::first_difference`] refused a step.
    #[error(transparent)]
    MachineStep(#[from] reward_fsm::StepError),
    /// A label's definition over an environment's signals ([`crate::Grounding::new`]) is unusable.
    #[error("label \"{label}\" defined as \"{expr}\": {message}")]
    LabelDefinition {
        /// The label.
        label: String,
        /// Its expression.
        expr: String,
        /// What is wrong.
        message: String,
    },
    /// A signal of a [`crate::Grounding`] is declared twice, has an invalid name, or is missing from
    /// the environment a labeller is made for.
    #[error("signal \"{signal}\": {message}")]
    SignalDeclaration {
        /// The signal.
        signal: String,
        /// What is wrong.
        message: String,
    },
    /// A label of the machine has no definition in the grounding it is written over.
    #[error(
        "label \"{label}\" has no definition over the environment's signals (defined: {})",
        quoted(defined)
    )]
    UndefinedLabel {
        /// The label.
        label: String,
        /// The labels the grounding defines.
        defined: Vec<String>,
    },
    /// A step could not be labelled (a signal that is not finite, too few values).
    #[error("labelling a step: {message}")]
    Labelling {
        /// reward-fsm's message.
        message: String,
    },
    /// The machine text built from the solution did not load, or does not reproduce an episode. Never
    /// expected: it means a bug in this crate.
    #[error("internal error (a bug in reward-inference): {message}")]
    Internal {
        /// What went wrong.
        message: String,
    },
}

fn empty_message(episodes: usize) -> String {
    match episodes {
        0 => "no episodes given: nothing to infer a machine from".to_string(),
        1 => "the one episode given has no step: nothing to infer a machine from".to_string(),
        n => format!("none of the {n} episodes given has a step: nothing to infer a machine from"),
    }
}

fn quoted(labels: &[String]) -> String {
    if labels.is_empty() {
        return "none".to_string();
    }
    let quoted: Vec<String> = labels.iter().map(|l| format!("\"{l}\"")).collect();
    quoted.join(", ")
}

fn states(n: usize) -> String {
    if n == 1 {
        "1 state".to_string()
    } else {
        format!("{n} states")
    }
}

fn bound_message(max: usize) -> String {
    let sizes = if max == 1 {
        "1 state is unsatisfiable".to_string()
    } else {
        format!("every size from 1 to {max} is unsatisfiable")
    };
    format!(
        "no machine of at most {} explains the episodes ({sizes}); raise the state bound",
        states(max)
    )
}

fn seconds(limit: Duration) -> String {
    format!("{} s", limit.as_secs_f64())
}

fn proven(tried: usize) -> String {
    match tried {
        0 | 1 => String::new(),
        2 => " (no machine of 1 state explains the episodes)".to_string(),
        n => format!(" (no machine of 1 to {} states explains the episodes)", n - 1),
    }
}

fn inconsistent_message(error: &Error) -> String {
    let Error::Inconsistent {
        first,
        second,
        step,
        first_reward,
        second_reward,
        first_terminated,
        second_terminated,
    } = error
    else {
        return String::new();
    };
    let mut message = format!(
        "episodes {first} and {second} see the same labels from the start to step {step} but disagree there:"
    );
    let mut parts = Vec::new();
    if first_terminated != second_terminated {
        let (ended, went_on) = if *first_terminated {
            (first, second)
        } else {
            (second, first)
        };
        parts.push(format!(
            " episode {ended} is terminated on it and episode {went_on} is not"
        ));
    }
    // Rewards are named when they are what differs; with a termination difference they may be equal.
    if first_reward.to_bits() != second_reward.to_bits() || parts.is_empty() {
        parts.push(format!(
            " reward {first_reward} in episode {first}, {second_reward} in episode {second}"
        ));
    }
    let _ = write!(message, "{}", parts.join(";"));
    message
}
