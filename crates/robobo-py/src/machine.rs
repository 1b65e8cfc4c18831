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

/// What one step of a machine gave (or, from `counterfactuals`, would have given from one phase).
#[pyclass(module = "robobo_lab._native", get_all, frozen)]
pub struct MachineStep {
    /// The total reward: the terms, plus bonus, terminal reward and shaping.
    reward: f64,
    /// The phase the step started in (whose terms were paid).
    phase: String,
    /// The phase after the step.
    next_phase: String,
    /// The index of `phase`.
    phase_index: usize,
    /// The index of `next_phase`.
    next_phase_index: usize,
    /// Whether a `Terminated` condition fired.
    terminated: bool,
    /// Whether a `Truncated` condition fired.
    truncated: bool,
    /// The rule that fired, if any.
    transition: Option<String>,
    /// The terminal condition that fired, if any.
    termination: Option<String>,
    /// The fired rule's bonus plus the entered phase's on-enter bonus.
    bonus: f64,
    /// The terminal condition's reward.
    terminal_reward: f64,
    /// The potential-based shaping.
    shaping: f64,
    /// Each term's reward, `(name, value)` in the machine's term order (see `terms`).
    term_rewards: Vec<(String, f64)>,
}

#[pymethods]
impl MachineStep {
    /// Each term's reward as a dict `{name: value}`.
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

/// A reward machine (reward-fsm) for any environment: `load` it, `bind` it to the environment's signal
/// names, then `reset` and `step` it with each step's signal values.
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
    /// The machine `path_or_name`: a `.ron` file, a reference-format `.txt` file, or a name of a built-in
    /// machine (`observation`, `state_machine`, ...). Errors name the file, line and column.
    #[staticmethod]
    fn load(path_or_name: &str) -> PyResult<Self> {
        let machine = compose::load_machine(path_or_name).map_err(raise)?;
        Ok(Self::of(machine))
    }

    /// The machine written in RON in `source`; `origin` names it in errors.
    #[staticmethod]
    #[pyo3(signature = (source, origin = "<string>"))]
    fn from_str(source: &str, origin: &str) -> PyResult<Self> {
        Ok(Self::of(
            Machine::from_ron_str(source, origin).map_err(machine_error)?,
        ))
    }

    /// Binds the machine to an environment's signal names (in the order `step` gets values; it may name
    /// more signals than the machine reads, but must name all it reads), with discount `gamma` for
    /// potential-based shaping. Returns the machine itself, reset.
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

    /// Starts an episode in the initial phase. With `values` (the environment's reset signals), `prev`,
    /// `delta` and the first potential are computed on them.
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

    /// One step with this step's signal values: a `MachineStep` (reward, phases, terminated, truncated,
    /// each term's reward). NaN or infinite values raise `RewardMachineError`.
    fn step(&mut self, values: &Bound<'_, PyAny>) -> PyResult<MachineStep> {
        let v = self.values(values)?;
        let (bound, _) = self.bound()?;
        // The outcome borrows the bound machine; its names come from the shared definition (an `Arc`).
        let machine = bound.machine().clone();
        let o = bound.step(&v).map_err(machine_error)?;
        Ok(machine_step!(&machine, o))
    }

    /// What a step with `values` would give from every phase (counterfactual experience, CRM): one
    /// `MachineStep` per phase, in phase order. Call it before `step` with the same values; it does not
    /// change the machine.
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

    /// The one-hot phase (float32 list of `num_phases` entries) after the last step.
    fn phase_one_hot(&mut self) -> PyResult<Vec<f32>> {
        let (bound, _) = self.bound()?;
        let mut out = vec![0.0f32; bound.num_phases()];
        bound.phase_one_hot(&mut out).map_err(machine_error)?;
        Ok(out)
    }

    /// The current phase's name (bound machines only).
    #[getter]
    fn phase(&mut self) -> PyResult<String> {
        Ok(self.bound()?.0.phase_name().to_string())
    }

    /// The machine's name.
    #[getter]
    fn name(&self) -> &str {
        self.machine.name()
    }

    /// The signals the machine reads.
    #[getter]
    fn signal_names(&self) -> Vec<String> {
        self.machine.signal_names().map(str::to_string).collect()
    }

    /// The phase names, in index order.
    #[getter]
    fn phase_names(&self) -> Vec<String> {
        self.machine.phase_names().map(str::to_string).collect()
    }

    /// The number of phases.
    #[getter]
    fn num_phases(&self) -> usize {
        self.machine.num_phases()
    }

    /// The reward terms' names.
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
