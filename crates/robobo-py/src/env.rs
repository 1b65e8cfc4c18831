//! One task with a reward machine, for the Gymnasium environment of the Python layer.

use numpy::{IntoPyArray, PyArray1, PyArray3, PyArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::compose::{self, Composed};
use crate::raise;

/// Gymnasium's step tuple: observation, reward, terminated, truncated, info.
type StepTuple<'py> = (Bound<'py, PyArray1<f32>>, f32, bool, bool, Bound<'py, PyDict>);

/// One arena task composed with a reward machine, stepped from Python.
///
/// The raw env behind ``robobo_lab.RoboboEnv`` (which adds Gymnasium's spaces, seeding and
/// rendering): ``reset(seed)`` then ``step(action)`` until ``terminated`` or ``truncated``.
///
/// Args:
///     task (str): An arena task name (see ``task_names``) or a path to a task ``.ron`` file.
///     reward (str): A reward machine name (see ``reward_names``) or a path to a ``.ron`` or
///         reference-format ``.txt`` machine.
///     phase_observation (bool): Append the machine's one-hot phase (``len(phase_names)`` entries)
///         to the observation.
///     gamma (float): The learner's discount, used by the machine's potential-based shaping.
///
/// Raises:
///     RewardMachineError: The machine does not load, or reads a signal the task does not give.
///     ValueError: An unknown task or machine name (the message lists the valid ones) or a task file
///         that does not load.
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
    /// Composes ``task`` with ``reward``; see the class's documentation.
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

    /// Starts the episode ``seed``.
    ///
    /// Args:
    ///     seed (int): The episode's seed (0..2**64-1): the arena's layout and the robot's start, the
    ///         same episode robobo-lab's command line plays for this seed.
    ///
    /// Returns:
    ///     numpy.ndarray: The first observation, float32, shape ``(D,)``.
    ///
    /// Raises:
    ///     ValueError: The machine refuses the first step's signal values (NaN or infinite).
    ///     OverflowError: ``seed`` is negative or does not fit 64 bits.
    fn reset<'py>(&mut self, py: Python<'py>, seed: u64) -> PyResult<Bound<'py, PyArray1<f32>>> {
        self.inner.reset(seed).map_err(raise)?;
        Ok(PyArray1::from_slice(py, self.inner.observation()))
    }

    /// One step of the task and the machine.
    ///
    /// Args:
    ///     action (int): The action's index, in ``0..num_actions`` (see ``action_names``); it holds its
    ///         wheel speeds for ``action_duration`` seconds of simulated time.
    ///
    /// Returns:
    ///     tuple: ``(observation, reward, terminated, truncated, info)`` as Gymnasium's ``step``: the
    ///     float32 observation of shape ``(D,)``; the shaped reward (float); ``terminated``, the task's
    ///     end or a machine's ``Terminated`` condition; ``truncated``, the time limit or a machine's
    ///     ``Truncated`` condition (never both); ``info`` as ``info()`` gives it.
    ///
    /// Raises:
    ///     ValueError: ``action`` is out of range, or the episode has ended (``reset`` first).
    ///     RewardMachineError: The machine's step fails (a signal is NaN or infinite).
    ///     OverflowError: ``action`` is negative.
    ///     TypeError: ``action`` is not an integer.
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

    /// The state after the last step or reset, as Gymnasium's ``info``.
    ///
    /// Returns:
    ///     dict: ``metrics`` (a dict: ``steps``, ``collisions``, ``distance_travelled`` and
    ///     ``distance_without_collision`` in m, ``food_collected``, ``delivered``, ``steps_to_deliver``
    ///     (None until delivered), and the task's primary metric as ``primary`` with its
    ///     ``primary_name`` and ``primary_unit``), ``phase`` (the machine's phase name),
    ///     ``phase_index``, ``terms`` (``{term name: its reward on the last step}``) and ``end``
    ///     (``"running"``, ``"terminated:<who>"`` or ``"truncated:<who>"``).
    fn info<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        info(py, &self.inner)
    }

    /// The bounds of every observation value.
    ///
    /// Returns:
    ///     tuple[numpy.ndarray, numpy.ndarray]: ``(low, high)``, float32 arrays of shape ``(D,)``; the
    ///     one-hot phase's entries lie in 0..1.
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

    /// int: The number of discrete actions.
    #[getter]
    fn num_actions(&self) -> usize {
        self.inner.num_actions()
    }

    /// list[str]: The action names, in index order (``"forward_right"``, ...).
    #[getter]
    fn action_names(&self) -> Vec<String> {
        self.inner
            .sim()
            .action_names()
            .iter()
            .map(|s| s.to_string())
            .collect()
    }

    /// str: The task's name (the name in its file, not the path).
    #[getter]
    fn task_name(&self) -> &str {
        &self.task
    }

    /// str: The reward machine's name (the name in its file, not the path).
    #[getter]
    fn reward_name(&self) -> &str {
        &self.reward
    }

    /// int: The task's time limit, in agent steps: the step that reaches it is ``truncated``.
    #[getter]
    fn time_limit(&self) -> u32 {
        self.inner.sim().task().time_limit
    }

    /// float: How long an action holds its wheel speeds, in seconds of simulated time.
    #[getter]
    fn action_duration(&self) -> f64 {
        self.inner.sim().task().physics.action_duration
    }

    /// list[str]: The machine's phase names, in index order (``info["phase_index"]`` indexes them).
    #[getter]
    fn phase_names(&self) -> Vec<String> {
        self.inner
            .machine()
            .machine()
            .phase_names()
            .map(str::to_string)
            .collect()
    }

    /// list[str]: The machine's reward term names (the keys of ``info["terms"]``).
    #[getter]
    fn term_names(&self) -> Vec<String> {
        self.inner.machine().machine().term_names().to_vec()
    }

    /// list[str]: The simulator's signal names, in the order of ``signals()``.
    #[getter]
    fn signal_names(&self) -> Vec<String> {
        self.inner
            .sim()
            .signal_names()
            .iter()
            .map(|s| s.to_string())
            .collect()
    }

    /// The simulator's signal values after the last step or reset.
    ///
    /// Returns:
    ///     numpy.ndarray: float64, shape ``(len(signal_names),)``, in the order of ``signal_names``.
    fn signals<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.inner.sim().signals())
    }

    /// The arena drawn from above, with the camera's image inset.
    ///
    /// Args:
    ///     size (int): The picture's width and height, in pixels.
    ///
    /// Returns:
    ///     numpy.ndarray: uint8 RGB, shape ``(size, size, 3)``, top row first.
    #[pyo3(signature = (size = 256))]
    fn render<'py>(&self, py: Python<'py>, size: u32) -> PyResult<Bound<'py, PyArray3<u8>>> {
        image_array(py, robobo_sim::render_frame(self.inner.sim(), size))
    }

    /// The front camera's current image.
    ///
    /// Args:
    ///     scale (int): Pixels per camera pixel (1: the task's camera resolution).
    ///
    /// Returns:
    ///     numpy.ndarray: uint8 RGB, shape ``(H * scale, W * scale, 3)``, top row first.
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
