//! reward-fsm's machines on their own, for any environment that names its signals (Gymnasium's
//! classic-control envs included): load, bind, reset, step, counterfactuals.

use numpy::PyReadonlyArray1;
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use reward_fsm::{BoundMachine, Counterfactual, Machine};

use crate::{RewardMachineError, compose, raise};

/// A [`MachineStep`] from a step's or a counterfactual's outcome (`reward_fsm::StepOutcome` and
/// `CounterfactualOutcome` have the same fields), naming phases and terms by index without collecting
/// the machine's name lists on every step.
macro_rules! machine_step {
    ($machine:expr, $o:expr) => {{
        let (machine, o) = ($machine, $o);
        let phase_name = |i: usize| machine.phase_names().nth(i).unwrap_or_default().to_string();
        MachineStep {
            reward: o.reward,
            phase: phase_name(o.phase),
            next_phase: phase_name(o.next_phase),
            phase_index: o.phase,
            next_phase_index: o.next_phase,
            terminated: o.terminated(),
            truncated: o.truncated(),
            transition: o.transition.map(|t| t.name.to_string()),
            termination: o.termination.map(|t| t.reason.to_string()),
            bonus: o.bonus,
            terminal_reward: o.terminal_reward,
            shaping: o.shaping,
            term_rewards: (machine.term_names().iter().cloned())
                .zip(o.terms.iter().copied())
                .collect(),
        }
    }};
}

/// What one step of a ``RewardMachine`` gave, or from ``counterfactuals`` would give from one phase.
///
/// Returned by ``RewardMachine.step`` and ``RewardMachine.counterfactuals``; read-only, and not built
/// from Python. ``reward == sum(terms.values()) + bonus + terminal_reward + shaping``.
#[pyclass(module = "robobo_lab._native", get_all, frozen)]
pub struct MachineStep {
    /// float: The total reward: the terms, plus ``bonus``, ``terminal_reward`` and ``shaping``.
    reward: f64,
    /// str: The phase the step started in (whose terms were paid).
    phase: String,
    /// str: The phase after the step.
    next_phase: String,
    /// int: The index of ``phase`` in ``RewardMachine.phase_names``.
    phase_index: usize,
    /// int: The index of ``next_phase`` in ``RewardMachine.phase_names``.
    next_phase_index: usize,
    /// bool: Whether a ``Terminated`` condition fired (the episode ends; do not bootstrap).
    terminated: bool,
    /// bool: Whether a ``Truncated`` condition fired (the episode ends; bootstrap).
    truncated: bool,
    /// str | None: The name of the transition rule that fired, or None.
    transition: Option<String>,
    /// str | None: The reason of the terminal condition that fired, or None.
    termination: Option<String>,
    /// float: The fired rule's bonus plus the entered phase's on-enter bonus.
    bonus: f64,
    /// float: The terminal condition's reward (0.0 when none fired).
    terminal_reward: f64,
    /// float: The potential-based shaping, ``gamma * phi(next) - phi(current)``.
    shaping: f64,
    /// list[tuple[str, float]]: Each term's reward as ``(name, value)``, in the machine's term order.
    term_rewards: Vec<(String, f64)>,
}

#[pymethods]
impl MachineStep {
    /// dict[str, float]: Each term's reward, ``{name: value}`` (a new dict on every read).
    #[getter]
    fn terms<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let terms = PyDict::new(py);
        for (name, value) in &self.term_rewards {
            terms.set_item(name, value)?;
        }
        Ok(terms)
    }

    fn __repr__(&self) -> String {
        format!(
            "MachineStep(reward={}, phase={:?}, next_phase={:?}, terminated={}, truncated={}, transition={:?}, termination={:?})",
            self.reward,
            self.phase,
            self.next_phase,
            self.terminated,
            self.truncated,
            self.transition,
            self.termination
        )
    }
}

/// A reward machine (reward-fsm) for any environment.
///
/// Get one with ``RewardMachine.load`` (a file or a built-in name), ``RewardMachine.from_str`` (RON
/// text) or ``learn_machine``; ``bind`` it to the environment's signal names, then ``reset`` it at the
/// start of each episode and ``step`` it with each step's signal values. A step's values are a 1-D
/// float array or a sequence of floats in the bound names' order, or a dict ``{name: value}`` that has
/// every bound name. ``robobo_lab.wrappers.RewardMachineWrapper`` does this for a Gymnasium env.
///
/// Example:
///     machine = RewardMachine.load("state_machine").bind(env_signal_names)
///     machine.reset(first_values)
///     step = machine.step(values)   # step.reward, step.terminated, step.terms, ...
#[pyclass(module = "robobo_lab._native")]
pub struct RewardMachine {
    machine: Machine,
    bound: Option<(BoundMachine, Vec<String>)>,
    counterfactuals: Vec<Counterfactual>,
}

fn machine_error(e: impl std::fmt::Display) -> PyErr {
    RewardMachineError::new_err(e.to_string())
}

impl RewardMachine {
    fn bound(&mut self) -> PyResult<&mut (BoundMachine, Vec<String>)> {
        self.bound.as_mut().ok_or_else(|| {
            PyValueError::new_err("bind the machine to signal names first (RewardMachine.bind)")
        })
    }

    /// `values` (a 1-D float array or list in the bound names' order, or a dict by name) as a vector.
    fn values(&mut self, values: &Bound<'_, PyAny>) -> PyResult<Vec<f64>> {
        let (_, names) = self.bound()?;
        if let Ok(dict) = values.cast::<PyDict>() {
            let mut out = Vec::with_capacity(names.len());
            for name in names.iter() {
                match dict.get_item(name)? {
                    Some(v) => out.push(v.extract::<f64>()?),
                    None => {
                        return Err(PyValueError::new_err(format!(
                            "signal {name:?} missing from the dict (the machine is bound to: {})",
                            names.join(", ")
                        )));
                    }
                }
            }
            return Ok(out);
        }
        let out: Vec<f64> = if let Ok(array) = values.extract::<PyReadonlyArray1<'_, f64>>() {
            array
                .as_slice()
                .map(<[f64]>::to_vec)
                .unwrap_or_else(|_| array.as_array().to_vec())
        } else {
            values.extract::<Vec<f64>>().map_err(|_| {
                PyTypeError::new_err(format!(
                    "signal values must be a 1-D float array, a sequence of floats or a dict, not {}",
                    values
                        .get_type()
                        .name()
                        .map_or_else(|_| "?".into(), |n| n.to_string())
                ))
            })?
        };
        if out.len() != names.len() {
            return Err(PyValueError::new_err(format!(
                "expected {} signal values ({}), found {}",
                names.len(),
                names.join(", "),
                out.len()
            )));
        }
        Ok(out)
    }
}

#[pymethods]
impl RewardMachine {
    /// Loads a machine from a file or by name.
    ///
    /// Args:
    ///     path_or_name (str): A ``.ron`` file, a reference-format ``.txt`` file, or the name of a
    ///         built-in machine or of one in ``./scenarios/rewards`` (see ``reward_names``).
    ///
    /// Returns:
    ///     RewardMachine: The machine, not yet bound.
    ///
    /// Raises:
    ///     RewardMachineError: The file does not parse or validate; the message names the file, line
    ///         and column.
    ///     ValueError: An unknown name (the message lists the valid ones) or an unreadable file.
    #[staticmethod]
    fn load(path_or_name: &str) -> PyResult<Self> {
        let machine = compose::load_machine(path_or_name).map_err(raise)?;
        Ok(Self::of(machine))
    }

    /// Parses a machine written in RON.
    ///
    /// Args:
    ///     source (str): The machine's RON text, as in a ``.ron`` file.
    ///     origin (str): What error messages call the text, in place of a file name.
    ///
    /// Returns:
    ///     RewardMachine: The machine, not yet bound.
    ///
    /// Raises:
    ///     RewardMachineError: The text does not parse or validate; the message names ``origin``, the
    ///         line and the column.
    #[staticmethod]
    #[pyo3(signature = (source, origin = "<string>"))]
    fn from_str(source: &str, origin: &str) -> PyResult<Self> {
        Ok(Self::of(
            Machine::from_ron_str(source, origin).map_err(machine_error)?,
        ))
    }

    /// Binds the machine to an environment's signal names, and resets it.
    ///
    /// Args:
    ///     signal_names (Sequence[str]): The environment's signal names, in the order ``step`` gets
    ///         values in; they may include signals the machine does not read, but must include every
    ///         one it reads (``signal_names``), each once.
    ///     gamma (float): The learner's discount, for potential-based shaping.
    ///
    /// Returns:
    ///     RewardMachine: The machine itself, so that ``RewardMachine.load(p).bind(names)`` chains.
    ///
    /// Raises:
    ///     RewardMachineError: A signal the machine reads is missing, or a name is listed twice.
    ///     TypeError: ``signal_names`` is a ``str`` or not a sequence of ``str``.
    #[pyo3(signature = (signal_names, gamma = 0.99))]
    fn bind(
        mut slf: PyRefMut<'_, Self>,
        signal_names: Vec<String>,
        gamma: f64,
    ) -> PyResult<PyRefMut<'_, Self>> {
        let bound = slf.machine.bind(&signal_names, gamma).map_err(machine_error)?;
        slf.counterfactuals = vec![Counterfactual::default(); bound.num_phases()];
        slf.bound = Some((bound, signal_names));
        Ok(slf)
    }

    /// Starts an episode in the initial phase.
    ///
    /// Args:
    ///     values (numpy.ndarray | Sequence[float] | dict[str, float] | None): The environment's signal
    ///         values at the reset, as ``step`` takes them; the machine's ``prev`` and ``delta`` and the
    ///         first potential are computed from them. None starts without them.
    ///
    /// Raises:
    ///     ValueError: The machine is not bound, or ``values`` has the wrong length or lacks a name.
    ///     TypeError: ``values`` is not an array, a sequence of floats or a dict.
    ///     RewardMachineError: A value is NaN or infinite.
    #[pyo3(signature = (values = None))]
    fn reset(&mut self, values: Option<&Bound<'_, PyAny>>) -> PyResult<()> {
        match values {
            None => self.bound()?.0.reset(),
            Some(v) => {
                let v = self.values(v)?;
                self.bound()?.0.reset_with(&v).map_err(machine_error)?;
            }
        }
        Ok(())
    }

    /// Steps the machine with one environment step's signal values.
    ///
    /// Args:
    ///     values (numpy.ndarray | Sequence[float] | dict[str, float]): The signal values after the
    ///         environment's step: a 1-D array or a sequence in the bound names' order, or a dict that
    ///         has every bound name.
    ///
    /// Returns:
    ///     MachineStep: The reward, the phase before and after, whether the machine terminated or
    ///     truncated the episode, and each term's reward.
    ///
    /// Raises:
    ///     ValueError: The machine is not bound, or ``values`` has the wrong length or lacks a name.
    ///     TypeError: ``values`` is not an array, a sequence of floats or a dict.
    ///     RewardMachineError: A value is NaN or infinite, or the episode has already ended.
    fn step(&mut self, values: &Bound<'_, PyAny>) -> PyResult<MachineStep> {
        let v = self.values(values)?;
        let (bound, _) = self.bound()?;
        // The outcome borrows the bound machine; its names come from the shared definition (an `Arc`).
        let machine = bound.machine().clone();
        let o = bound.step(&v).map_err(machine_error)?;
        Ok(machine_step!(&machine, o))
    }

    /// What a step with ``values`` would give from every phase (counterfactual experience, CRM).
    ///
    /// Call it before ``step`` with the same values; it does not change the machine.
    ///
    /// Args:
    ///     values (numpy.ndarray | Sequence[float] | dict[str, float]): As ``step`` takes them.
    ///
    /// Returns:
    ///     list[MachineStep]: One per phase, in phase order: the step as if the machine were in that
    ///     phase.
    ///
    /// Raises:
    ///     ValueError: The machine is not bound, or ``values`` has the wrong length or lacks a name.
    ///     TypeError: ``values`` is not an array, a sequence of floats or a dict.
    ///     RewardMachineError: A value is NaN or infinite, or the episode has already ended.
    fn counterfactuals(&mut self, values: &Bound<'_, PyAny>) -> PyResult<Vec<MachineStep>> {
        let v = self.values(values)?;
        let mut out = std::mem::take(&mut self.counterfactuals);
        let (bound, _) = self.bound()?;
        let result = bound.evaluate_from_every_phase(&v, &mut out);
        let steps = result.map_err(machine_error).and_then(|()| {
            (0..bound.num_phases())
                .map(|u| {
                    let o = bound.counterfactual(u).map_err(machine_error)?;
                    Ok(machine_step!(bound.machine(), o))
                })
                .collect::<PyResult<Vec<_>>>()
        });
        self.counterfactuals = out;
        steps
    }

    /// The current phase, one-hot.
    ///
    /// Returns:
    ///     list[float]: ``num_phases`` entries, 1.0 at the current phase's index and 0.0 elsewhere.
    ///
    /// Raises:
    ///     ValueError: The machine is not bound.
    fn phase_one_hot(&mut self) -> PyResult<Vec<f32>> {
        let (bound, _) = self.bound()?;
        let mut out = vec![0.0f32; bound.num_phases()];
        bound.phase_one_hot(&mut out).map_err(machine_error)?;
        Ok(out)
    }

    /// str: The current phase's name. Reading it raises ``ValueError`` before ``bind``.
    #[getter]
    fn phase(&mut self) -> PyResult<String> {
        Ok(self.bound()?.0.phase_name().to_string())
    }

    /// str: The machine's name (the ``name`` in its file).
    #[getter]
    fn name(&self) -> &str {
        self.machine.name()
    }

    /// list[str]: The signals the machine reads, the names ``bind`` must include.
    #[getter]
    fn signal_names(&self) -> Vec<String> {
        self.machine.signal_names().map(str::to_string).collect()
    }

    /// list[str]: The phase names, in index order (an episode starts in the file's ``initial`` phase).
    #[getter]
    fn phase_names(&self) -> Vec<String> {
        self.machine.phase_names().map(str::to_string).collect()
    }

    /// int: The number of phases.
    #[getter]
    fn num_phases(&self) -> usize {
        self.machine.num_phases()
    }

    /// list[str]: The reward terms' names, in the order of ``MachineStep.term_rewards``.
    #[getter]
    fn term_names(&self) -> Vec<String> {
        self.machine.term_names().to_vec()
    }

    fn __repr__(&self) -> String {
        format!(
            "RewardMachine({:?}, phases={:?})",
            self.machine.origin(),
            self.phase_names()
        )
    }
}

impl RewardMachine {
    /// The machine, not yet bound.
    pub(crate) fn of(machine: Machine) -> Self {
        RewardMachine {
            machine,
            bound: None,
            counterfactuals: Vec::new(),
        }
    }
}
