//! `robobo_lab.learn_machine`: the smallest reward machine that explains labelled episodes
//! (reward-inference), as a [`RewardMachine`].

use std::collections::BTreeSet;
use std::time::Duration;

use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyList, PyString, PyTuple};
use reward_inference::{Episode, InferenceOptions, Step};

use crate::RewardMachineError;
use crate::machine::RewardMachine;

/// The name of a Python object's type, for error messages.
fn type_name(object: &Bound<'_, PyAny>) -> String {
    object
        .get_type()
        .name()
        .map_or_else(|_| "?".into(), |n| n.to_string())
}

/// One step, `(labels, reward)` or `(labels, reward, terminated)`; `at` names it (`episodes[e][s]`).
fn step(item: &Bound<'_, PyAny>, at: &str) -> PyResult<Step> {
    let tuple = if let Ok(tuple) = item.cast::<PyTuple>() {
        tuple.clone()
    } else if let Ok(list) = item.cast::<PyList>() {
        list.to_tuple()
    } else {
        return Err(PyTypeError::new_err(format!(
            "{at}: a step is a tuple (labels, reward) or (labels, reward, terminated), not {}",
            type_name(item)
        )));
    };
    if !(2..=3).contains(&tuple.len()) {
        return Err(PyValueError::new_err(format!(
            "{at}: a step is a tuple (labels, reward) or (labels, reward, terminated), not {} items",
            tuple.len()
        )));
    }
    let names = tuple.get_item(0)?;
    let labels_error = || {
        PyTypeError::new_err(format!(
            "{at}: the labels are an iterable of the names of the labels that hold (e.g. [\"a\"] or set()), not {}",
            type_name(&names)
        ))
    };
    if names.is_instance_of::<PyString>() {
        return Err(labels_error());
    }
    let mut labels = Vec::new();
    for name in names.try_iter().map_err(|_| labels_error())? {
        let name = name?;
        labels.push(name.extract::<String>().map_err(|_| {
            PyTypeError::new_err(format!("{at}: a label name is a str, not {}", type_name(&name)))
        })?);
    }
    let reward = tuple.get_item(1)?;
    let reward = reward.extract::<f64>().map_err(|_| {
        PyTypeError::new_err(format!("{at}: the reward is a float, not {}", type_name(&reward)))
    })?;
    let terminated = match tuple.len() {
        3 => tuple.get_item(2)?.is_truthy()?,
        _ => false,
    };
    Ok(Step {
        labels,
        reward,
        terminated,
    })
}

/// The reward machine with the fewest states that explains labelled episodes.
///
/// Stepped from its initial phase through every episode, the machine pays each step's reward and ends
/// (``terminated``) exactly on the steps marked terminated. Sizes from a lower bound up to
/// ``max_states`` are tried in turn, a SAT problem each (reward-inference), with the GIL released.
///
/// Args:
///     episodes (Iterable[Iterable[tuple]]): The episodes, each an iterable of steps
///         ``(labels, reward)`` or ``(labels, reward, terminated)`` (tuples or lists): ``labels`` an
///         iterable of the names of the labels that held on the step (``["a"]``, ``{"a", "b"}``,
///         ``()``), ``reward`` the reward it paid (float), ``terminated`` whether the task ended the
///         episode on it (only an episode's last step can be; an episode without it is a recording
///         that stopped).
///     labels (Sequence[str] | None): The label names, in the order of the machine's signals; None
///         takes every name that occurs in the episodes, sorted.
///     max_states (int): The largest number of states to try.
///     tolerance (float): Rewards within it are one reward (absolute below 1 in magnitude, relative
///         above), and the machine pays the smallest of them.
///     time_limit (float | None): A bound on the search, in seconds of wall time; None for no limit.
///
/// Returns:
///     RewardMachine: Phases ``u0`` (initial) to ``u<n-1>`` and one signal per label, not yet bound.
///     Bind it to the label names (``machine.bind(machine.signal_names)``) and step it with 1.0 for
///     a label that holds and 0.0 for one that does not, or pass it to
///     ``robobo_lab.wrappers.RewardMachineWrapper``. Labels are matched as exact sets; a label set
///     the episodes never show in a phase stays in that phase.
///
/// Raises:
///     RewardMachineError: No machine is found, with reward-inference's message: episodes that
///         contradict each other (the same labels, different rewards or ends; episodes and steps
///         numbered from 0), a label not in ``labels``, no step at all, no machine within
///         ``max_states`` or ``time_limit`` (with the largest size tried), or ``max_states`` 0.
///     TypeError: A step, its labels or its reward has the wrong type; the message names the step as
///         ``episodes[e][s]``.
///     ValueError: A step has not 2 or 3 items (named as ``episodes[e][s]``), or ``tolerance`` or
///         ``time_limit`` is negative or not finite.
///
/// Example:
///     episodes = [[(["a"], 0.0), (["b"], 1.0, True)], [(["b"], 0.0), (["a"], 0.0), ([], 0.0)]]
///     machine = learn_machine(episodes)          # labels ["a", "b"]
///     machine.bind(machine.signal_names)
#[pyfunction]
#[pyo3(signature = (episodes, labels = None, *, max_states = 10, tolerance = 1e-9, time_limit = None))]
pub fn learn_machine(
    py: Python<'_>,
    episodes: &Bound<'_, PyAny>,
    labels: Option<Vec<String>>,
    max_states: usize,
    tolerance: f64,
    time_limit: Option<f64>,
) -> PyResult<RewardMachine> {
    // Checked here (reward-inference checks it too) to name the argument as Python spells it.
    if !(tolerance.is_finite() && tolerance >= 0.0) {
        return Err(PyValueError::new_err(format!(
            "tolerance is {tolerance}; it must be a finite number >= 0"
        )));
    }
    let time_limit = time_limit
        .map(|seconds| {
            Duration::try_from_secs_f64(seconds).map_err(|_| {
                PyValueError::new_err(format!(
                    "time_limit is a finite, non-negative number of seconds, not {seconds}"
                ))
            })
        })
        .transpose()?;
    let not_a_list = |what: &Bound<'_, PyAny>, at: &str| {
        PyTypeError::new_err(format!(
            "{at}: a list of episodes, each a list of (labels, reward[, terminated]) steps, not {}",
            type_name(what)
        ))
    };
    let mut parsed = Vec::new();
    for (e, episode) in episodes
        .try_iter()
        .map_err(|_| not_a_list(episodes, "episodes"))?
        .enumerate()
    {
        let episode = episode?;
        let at = format!("episodes[{e}]");
        let mut steps = Vec::new();
        for (s, item) in episode
            .try_iter()
            .map_err(|_| not_a_list(&episode, &at))?
            .enumerate()
        {
            steps.push(step(&item?, &format!("{at}[{s}]"))?);
        }
        parsed.push(Episode::new(steps));
    }
    let labels = labels.unwrap_or_else(|| {
        let names: BTreeSet<&String> = parsed
            .iter()
            .flat_map(|e| &e.steps)
            .flat_map(|s| &s.labels)
            .collect();
        names.into_iter().cloned().collect()
    });
    let options = InferenceOptions {
        max_states,
        reward_tolerance: tolerance,
        time_limit,
        ..InferenceOptions::default()
    };
    let inferred = py
        .detach(|| reward_inference::infer(&parsed, &labels, &options))
        .map_err(|e| RewardMachineError::new_err(e.to_string()))?;
    Ok(RewardMachine::of(inferred.into_machine()))
}
