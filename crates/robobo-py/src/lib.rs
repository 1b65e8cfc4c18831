//! robobo-lab from Python: the native module `robobo_lab._native` behind the pure-Python package
//! `robobo_lab` (python/robobo_lab). It exposes a task composed with a reward machine (robobo-compose's
//! composition, in `src/compose.rs`), a vector of them stepped on a thread pool with the GIL released, and
//! reward-fsm's machines on their own, for any environment, the smallest machine that explains labelled
//! episodes (reward-inference, in `src/learn.rs`), a trained run's policy bundle (robobo-export, in
//! `src/export.rs`), and the course's simulated Robobo on robobo-sim (`src/robobo.rs`). The Gymnasium classes are the Python layer's.

mod compose;
mod env;
mod export;
mod learn;
mod machine;
mod robobo;
mod vector;

use pyo3::create_exception;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use rand::{RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;

create_exception!(
    _native,
    RewardMachineError,
    PyValueError,
    concat!(
        "A reward machine's error (a ``ValueError``).\n\n",
        "Raised when a machine file does not parse or validate, when binding misses a signal the\n",
        "machine reads, when a step's signal values are NaN or infinite, and when ``learn_machine``\n",
        "finds no machine. Its message names the file, line and column, and the phase, rule or field\n",
        "at fault."
    )
);

/// A [`compose::Failure`] as the Python exception it stands for.
pub(crate) fn raise(failure: compose::Failure) -> PyErr {
    match failure {
        compose::Failure::Machine(message) => RewardMachineError::new_err(message),
        compose::Failure::Invalid(message) => PyValueError::new_err(message),
    }
}

/// The names of the arena tasks that ``ShapedEnv``, ``NativeVectorEnv`` and ``NativeRobobo`` accept.
///
/// Returns:
///     list[str]: The built-in task names and those of ``./scenarios/tasks/*.ron`` (relative to the
///     current directory, a local file overriding a built-in one of the same name), sorted.
#[pyfunction]
fn task_names() -> Vec<String> {
    compose::task_names()
}

/// The names of the reward machines that ``RewardMachine.load`` and the envs accept.
///
/// Returns:
///     list[str]: The built-in machine names and those of ``./scenarios/rewards/*.ron`` (relative to
///     the current directory, a local file overriding a built-in one of the same name), sorted.
#[pyfunction]
fn reward_names() -> Vec<String> {
    compose::reward_names()
}

/// The composed env's native rate, for the speed benchmark.
///
/// Steps ``task`` with ``reward`` ``steps`` times on the calling thread with the GIL released, with
/// actions drawn uniformly at random (a ChaCha8 stream seeded with ``seed``: the same distribution as
/// the benchmark's Python loops, so the robot collides and sees as often), resetting with seed
/// ``seed + k`` after episode ``k``; no Python runs in the loop.
///
/// Args:
///     task (str): An arena task name (see ``task_names``) or a path to a task ``.ron`` file.
///     reward (str): A reward machine name (see ``reward_names``) or a path to a ``.ron`` or
///         reference-format ``.txt`` machine.
///     steps (int): The number of steps to time.
///     seed (int): The first episode's seed and the action stream's seed.
///
/// Returns:
///     float: Steps per second of wall time.
///
/// Raises:
///     RewardMachineError: The machine does not load or bind to the task's signals.
///     ValueError: An unknown task or machine name (the message lists the valid ones) or a task file
///         that does not load.
#[pyfunction]
#[pyo3(signature = (task, reward, steps, seed = 0))]
fn native_steps_per_second(
    py: Python<'_>,
    task: &str,
    reward: &str,
    steps: usize,
    seed: u64,
) -> PyResult<f64> {
    let t = compose::load_task(task).map_err(raise)?;
    let m = compose::load_machine(reward).map_err(raise)?;
    let mut env = compose::Composed::new(&t, &m, 0.99, false).map_err(raise)?;
    py.detach(|| {
        env.reset(seed)?;
        let n = env.num_actions() as u64;
        let mut actions = ChaCha8Rng::seed_from_u64(seed);
        let mut episode = 0;
        let start = std::time::Instant::now();
        for _ in 0..steps {
            let s = env.step((actions.next_u64() % n) as usize)?;
            if s.terminated || s.truncated {
                episode += 1;
                env.reset(seed + episode)?;
            }
        }
        Ok(steps as f64 / start.elapsed().as_secs_f64())
    })
    .map_err(raise)
}

/// The native part of ``robobo_lab``, written in Rust.
///
/// ``ShapedEnv`` is one arena task composed with a reward machine, ``NativeVectorEnv`` many of them
/// stepped on a thread pool, ``RewardMachine`` a reward machine for any environment, ``learn_machine``
/// the smallest machine that explains labelled episodes, ``export_policy`` a trained run's policy bundle,
/// and ``NativeRobobo`` the learning-machines course's simulated Robobo. The pure-Python package wraps them as Gymnasium environments
/// (``robobo_lab.RoboboEnv``, ``robobo_lab.VectorEnv``) and as the course's interface
/// (``robobo_lab.SimulationRobobo``); use those unless you need the raw arrays.
#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("RewardMachineError", m.py().get_type::<RewardMachineError>())?;
    m.add_function(wrap_pyfunction!(task_names, m)?)?;
    m.add_function(wrap_pyfunction!(reward_names, m)?)?;
    m.add_function(wrap_pyfunction!(native_steps_per_second, m)?)?;
    m.add_class::<env::ShapedEnv>()?;
    m.add_class::<vector::NativeVectorEnv>()?;
    m.add_class::<machine::RewardMachine>()?;
    m.add_class::<machine::MachineStep>()?;
    m.add_function(wrap_pyfunction!(learn::learn_machine, m)?)?;
    m.add_function(wrap_pyfunction!(export::export_policy, m)?)?;
    m.add_class::<robobo::NativeRobobo>()?;
    m.add_function(wrap_pyfunction!(robobo::course_ir_layout, m)?)?;
    m.add_function(wrap_pyfunction!(robobo::ir_sensor_poses, m)?)?;
    Ok(())
}
