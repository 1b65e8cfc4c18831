//! One task with a reward machine, for the Gymnasium environment of the Python layer.

use numpy::{IntoPyArray, PyArray1, PyArray3, PyArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::compose::{self, Composed};
use crate::raise;

/// Gymnasium's step tuple: observation, reward, terminated, truncated, info.
type StepTuple<'py> = (Bound<'py, PyArray1<f32>>, f32, bool, bool, Bound<'py, PyDict>);

/// A task composed with a reward machine (`task` and `reward` are names or paths), stepped from Python.
#[pyclass(module = "robobo_lab._native", unsendable)]
pub struct ShapedEnv {
    pub(crate) inner: Composed,
    task: String,
    reward: String,
}

/// The task metrics, the phase and each term's reward of `env`'s last step, as Gymnasium's `info`.
pub(crate) fn info<'py>(py: Python<'py>, env: &Composed) -> PyResult<Bound<'py, PyDict>> {
    let info = PyDict::new(py);
    let m = env.sim().episode_metrics();
    let metrics = PyDict::new(py);
    metrics.set_item("steps", m.steps)?;
    metrics.set_item("collisions", m.collisions)?;
    metrics.set_item("distance_travelled", m.distance_travelled)?;
    metrics.set_item("distance_without_collision", m.distance_without_collision)?;
    metrics.set_item("food_collected", m.food_collected)?;
    metrics.set_item("delivered", m.delivered)?;
    metrics.set_item("steps_to_deliver", m.steps_to_deliver)?;
    // The task's primary metric (`food_collected` for collect, ...) under its own key too.
    let (name, unit) = env.sim().task().kind.primary_metric();
    metrics.set_item("primary", m.primary)?;
    metrics.set_item("primary_name", name)?;
    metrics.set_item("primary_unit", unit)?;
    info.set_item("metrics", metrics)?;
    let machine = env.machine();
    info.set_item("phase", machine.phase_name())?;
    info.set_item("phase_index", machine.phase())?;
    let terms = PyDict::new(py);
    for (name, value) in machine.machine().term_names().iter().zip(env.last_terms()) {
        terms.set_item(name, value)?;
    }
    info.set_item("terms", terms)?;
    info.set_item("end", env.end())?;
    Ok(info)
}

#[pymethods]
impl ShapedEnv {
    /// Composes task `task` with machine `reward` (names or paths); `gamma` is the learner's discount for
    /// potential-based shaping; `phase_observation` appends the machine's one-hot phase.
    #[new]
    #[pyo3(signature = (task, reward, phase_observation = false, gamma = 0.99))]
    fn new(task: &str, reward: &str, phase_observation: bool, gamma: f64) -> PyResult<Self> {
        let t = compose::load_task(task).map_err(raise)?;
        let m = compose::load_machine(reward).map_err(raise)?;
        let inner = Composed::new(&t, &m, gamma, phase_observation).map_err(raise)?;
        Ok(ShapedEnv {
            inner,
            task: t.name.clone(),
            reward: m.name().to_string(),
        })
    }

    /// Starts an episode from `seed` and returns its first observation (float32).
    fn reset<'py>(&mut self, py: Python<'py>, seed: u64) -> PyResult<Bound<'py, PyArray1<f32>>> {
        self.inner.reset(seed).map_err(raise)?;
        Ok(PyArray1::from_slice(py, self.inner.observation()))
    }

    /// One step: `(observation, reward, terminated, truncated, info)`. `action` must be an integer in
    /// `0..num_actions`.
    fn step<'py>(&mut self, py: Python<'py>, action: usize) -> PyResult<StepTuple<'py>> {
        let step = self.inner.step(action).map_err(raise)?;
        Ok((
            PyArray1::from_slice(py, self.inner.observation()),
            step.reward,
            step.terminated,
            step.truncated,
            info(py, &self.inner)?,
        ))
    }

    /// The task metrics, phase and last step's term rewards (as in `step`'s info).
    fn info<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        info(py, &self.inner)
    }

    /// Per observation value, its bounds `(low, high)` (float32 arrays); phase entries lie in 0..1.
    fn observation_bounds<'py>(
        &self,
        py: Python<'py>,
    ) -> (Bound<'py, PyArray1<f32>>, Bound<'py, PyArray1<f32>>) {
        let mut bounds = self.inner.sim().observation_bounds();
        bounds.resize(self.inner.observation().len(), (0.0, 1.0));
        let low: Vec<f32> = bounds.iter().map(|b| b.0).collect();
        let high: Vec<f32> = bounds.iter().map(|b| b.1).collect();
        (low.into_pyarray(py), high.into_pyarray(py))
    }

    /// The number of actions.
    #[getter]
    fn num_actions(&self) -> usize {
        self.inner.num_actions()
    }

    /// The action names, in index order.
    #[getter]
    fn action_names(&self) -> Vec<String> {
        self.inner
            .sim()
            .action_names()
            .iter()
            .map(|s| s.to_string())
            .collect()
    }

    /// The task's name.
    #[getter]
    fn task_name(&self) -> &str {
        &self.task
    }

    /// The reward machine's name.
    #[getter]
    fn reward_name(&self) -> &str {
        &self.reward
    }

    /// The task's time limit (agent steps).
    #[getter]
    fn time_limit(&self) -> u32 {
        self.inner.sim().task().time_limit
    }

    /// How long an action holds its wheel speeds (s of simulated time).
    #[getter]
    fn action_duration(&self) -> f64 {
        self.inner.sim().task().physics.action_duration
    }

    /// The machine's phase names.
    #[getter]
    fn phase_names(&self) -> Vec<String> {
        self.inner
            .machine()
            .machine()
            .phase_names()
            .map(str::to_string)
            .collect()
    }

    /// The machine's term names.
    #[getter]
    fn term_names(&self) -> Vec<String> {
        self.inner.machine().machine().term_names().to_vec()
    }

    /// The simulator's signal names, in the order of `signals()`.
    #[getter]
    fn signal_names(&self) -> Vec<String> {
        self.inner
            .sim()
            .signal_names()
            .iter()
            .map(|s| s.to_string())
            .collect()
    }

    /// The simulator's signal values after the last step or reset (float64).
    fn signals<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.inner.sim().signals())
    }

    /// The top-down picture with the camera inset, `size` pixels square: an `H x W x 3` uint8 RGB array.
    #[pyo3(signature = (size = 256))]
    fn render<'py>(&self, py: Python<'py>, size: u32) -> PyResult<Bound<'py, PyArray3<u8>>> {
        image_array(py, robobo_sim::render_frame(self.inner.sim(), size))
    }

    /// The front camera's current image at `scale` pixels per camera pixel: `H x W x 3` uint8 RGB.
    #[pyo3(signature = (scale = 1))]
    fn camera<'py>(&self, py: Python<'py>, scale: u32) -> PyResult<Bound<'py, PyArray3<u8>>> {
        image_array(py, robobo_sim::render_camera(self.inner.sim(), scale))
    }
}

/// An RGB image as an `H x W x 3` array, moved (not copied) into numpy.
fn image_array(py: Python<'_>, image: image::RgbImage) -> PyResult<Bound<'_, PyArray3<u8>>> {
    let (w, h) = (image.width() as usize, image.height() as usize);
    image
        .into_raw()
        .into_pyarray(py)
        .reshape([h, w, 3])
        .map_err(|e| PyValueError::new_err(e.to_string()))
}
