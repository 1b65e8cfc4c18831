//! Many composed tasks stepped together in Rust on a thread pool, with the GIL released, following
//! Gymnasium 1.x's autoreset (next-step mode): the step after an episode's end resets that env (its
//! action is ignored) and reports reward 0, neither terminated nor truncated.

use numpy::{IntoPyArray, PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray1, PyUntypedArrayMethods};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use rand::{RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use std::sync::Mutex;

use crate::compose::{self, Composed, Failure};
use crate::raise;

/// One env of the vector, with its own stream of episode seeds and its autoreset flag.
struct Slot {
    env: Composed,
    seeds: ChaCha8Rng,
    needs_reset: bool,
}

impl Slot {
    fn reset(&mut self, seed: u64) -> Result<(), Failure> {
        self.seeds = ChaCha8Rng::seed_from_u64(seed);
        self.needs_reset = false;
        self.env.reset(seed)
    }
}

/// What one env's step gave.
struct SlotStep {
    reward: f32,
    terminated: bool,
    truncated: bool,
    phase: i64,
    primary: f64,
}

/// Steps one env with `action` (or resets it, if its episode ended on the previous step) and writes its
/// observation to `out`.
fn step_slot(slot: &mut Slot, action: i64, out: &mut [f32]) -> Result<SlotStep, Failure> {
    let mut result = SlotStep {
        reward: 0.0,
        terminated: false,
        truncated: false,
        phase: 0,
        primary: 0.0,
    };
    if slot.needs_reset {
        let seed = slot.seeds.next_u64();
        slot.needs_reset = false;
        slot.env.reset(seed)?;
    } else {
        let action =
            usize::try_from(action).map_err(|_| Failure::Invalid(format!("action {action} is negative")))?;
        let step = slot.env.step(action)?;
        result.reward = step.reward;
        result.terminated = step.terminated;
        result.truncated = step.truncated;
        slot.needs_reset = step.terminated || step.truncated;
    }
    out.copy_from_slice(slot.env.observation());
    result.phase = slot.env.machine().phase() as i64;
    result.primary = slot.env.sim().episode_metrics().primary;
    Ok(result)
}

/// One step's work: each env a claim that any stepping thread may take. Thread `t` starts at the first env
/// of its own contiguous share (so while the threads keep pace, an env is stepped on the same thread every
/// time and stays in that core's cache) and then takes any env still unclaimed, so a thread slowed by a
/// costly reset or by the machine is helped by the others instead of being waited for, and the threads
/// finish within one env's step of each other. (Claims of one env measured better than of four: the
/// vector env at 64 envs on two threads kept 0.83-0.88 of two native loops' per-core rate, against
/// 0.79-0.83.)
struct Claims<'a> {
    claims: Vec<Mutex<Option<Claim<'a>>>>,
    threads: usize,
}

/// One env with its action and the places for its observation and result.
struct Claim<'a> {
    slot: &'a mut Slot,
    out: &'a mut [f32],
    action: i64,
    result: &'a mut Option<Result<SlotStep, Failure>>,
}

impl<'a> Claims<'a> {
    fn new(
        slots: &'a mut [Slot],
        out: &'a mut [f32],
        actions: &[i64],
        results: &'a mut [Option<Result<SlotStep, Failure>>],
        d: usize,
        threads: usize,
    ) -> Self {
        let claims = (slots.iter_mut())
            .zip(out.chunks_mut(d))
            .zip(actions)
            .zip(results.iter_mut())
            .map(|(((slot, out), &action), result)| {
                Mutex::new(Some(Claim {
                    slot,
                    out,
                    action,
                    result,
                }))
            })
            .collect();
        Claims { claims, threads }
    }

    /// Steps every env not yet claimed, beginning with thread `thread`'s own share.
    fn step_all(&self, thread: usize) {
        let n = self.claims.len();
        let start = thread * n / self.threads;
        for i in (start..n).chain(0..start) {
            // A lock another thread holds is that thread claiming the env. The lock is held only to take the
            // claim, never during a step, so it cannot be poisoned; a failed `try_lock` skips the env.
            let claimed = self.claims[i].try_lock().ok().and_then(|mut c| c.take());
            if let Some(claim) = claimed {
                *claim.result = Some(step_slot(claim.slot, claim.action, claim.out));
            }
        }
    }
}

/// ``num_envs`` copies of an arena task with a reward machine, stepped together in Rust.
///
/// The raw vector env behind ``robobo_lab.VectorEnv`` (which adds Gymnasium's spaces, seeding and
/// ``infos``). ``reset`` and ``step`` work on every env at once, on a thread pool with the GIL released,
/// and return one ``(N, D)`` observation array. Autoreset follows Gymnasium 1.x's next-step mode: the
/// step after an env's episode ends resets that env (its action is ignored), drawing its seed from a
/// stream seeded by its last reset's seed, and reports reward 0, neither terminated nor truncated.
///
/// Args:
///     task (str): An arena task name (see ``task_names``) or a path to a task ``.ron`` file.
///     reward (str): A reward machine name (see ``reward_names``) or a path to a ``.ron`` or
///         reference-format ``.txt`` machine.
///     num_envs (int): The number of envs N, at least 1.
///     phase_observation (bool): Append the machine's one-hot phase to each observation.
///     gamma (float): The learner's discount, used by the machine's potential-based shaping.
///     threads (int): The threads that step the envs, the calling thread included (at most
///         ``num_envs``); 0 takes ``RAYON_NUM_THREADS``, else one per core.
///
/// Raises:
///     RewardMachineError: The machine does not load, or reads a signal the task does not give.
///     ValueError: ``num_envs`` is 0, an unknown task or machine name (the message lists the valid
///         ones), a task file that does not load, or the thread pool cannot start.
#[pyclass(module = "robobo_lab._native")]
pub struct NativeVectorEnv {
    slots: Vec<Slot>,
    /// The threads stepping the envs, the calling thread included.
    threads: usize,
    /// `threads - 1` workers beside the calling thread (none for one thread).
    pool: Option<rayon::ThreadPool>,
    observation_len: usize,
}

/// The stepping threads asked for: `threads`, or (0) `RAYON_NUM_THREADS`, else one per core.
fn thread_count(threads: usize) -> usize {
    if threads > 0 {
        return threads;
    }
    std::env::var("RAYON_NUM_THREADS")
        .ok()
        .and_then(|v| v.parse::<usize>().ok())
        .filter(|&n| n > 0)
        .or_else(|| std::thread::available_parallelism().ok().map(|n| n.get()))
        .unwrap_or(1)
}

/// The step's arrays: observations `(N, D)`, rewards, terminated, truncated, phase indices and the task's
/// primary metric.
type Batch<'py> = (
    Bound<'py, PyArray2<f32>>,
    Bound<'py, PyArray1<f32>>,
    Bound<'py, PyArray1<bool>>,
    Bound<'py, PyArray1<bool>>,
    Bound<'py, PyArray1<i64>>,
    Bound<'py, PyArray1<f64>>,
);

impl NativeVectorEnv {
    /// Each env's current observation written into one `(N, D)` buffer, which numpy then owns (moved, not
    /// copied).
    fn observations<'py>(&self, py: Python<'py>, buffer: Vec<f32>) -> PyResult<Bound<'py, PyArray2<f32>>> {
        buffer
            .into_pyarray(py)
            .reshape([self.slots.len(), self.observation_len])
            .map_err(|e| PyValueError::new_err(e.to_string()))
    }
}

#[pymethods]
impl NativeVectorEnv {
    /// Builds ``num_envs`` envs of ``task`` with ``reward``; see the class's documentation.
    #[new]
    #[pyo3(signature = (task, reward, num_envs, phase_observation = false, gamma = 0.99, threads = 0))]
    fn new(
        task: &str,
        reward: &str,
        num_envs: usize,
        phase_observation: bool,
        gamma: f64,
        threads: usize,
    ) -> PyResult<Self> {
        if num_envs == 0 {
            return Err(PyValueError::new_err("num_envs must be at least 1"));
        }
        let t = compose::load_task(task).map_err(raise)?;
        let m = compose::load_machine(reward).map_err(raise)?;
        let slots = (0..num_envs)
            .map(|i| {
                Ok(Slot {
                    env: Composed::new(&t, &m, gamma, phase_observation).map_err(raise)?,
                    seeds: ChaCha8Rng::seed_from_u64(i as u64),
                    needs_reset: false,
                })
            })
            .collect::<PyResult<Vec<_>>>()?;
        let observation_len = slots[0].env.observation().len();
        // The calling thread steps a share of the envs itself, so a pool of one thread fewer is enough, and a
        // step costs one wake-up of the workers, not a round trip of the caller through the pool.
        let threads = thread_count(threads).min(num_envs);
        let pool = if threads > 1 {
            Some(
                rayon::ThreadPoolBuilder::new()
                    .num_threads(threads - 1)
                    .build()
                    .map_err(|e| PyValueError::new_err(format!("cannot start the thread pool: {e}")))?,
            )
        } else {
            None
        };
        Ok(NativeVectorEnv {
            slots,
            threads,
            pool,
            observation_len,
        })
    }

    /// int: The number of envs N.
    #[getter]
    fn num_envs(&self) -> usize {
        self.slots.len()
    }

    /// int: The number of threads that step the envs, the calling thread included.
    #[getter]
    fn threads(&self) -> usize {
        self.threads
    }

    /// Resets every env, env ``i`` to episode ``seeds[i]``.
    ///
    /// Args:
    ///     seeds (Sequence[int]): One episode seed per env (each 0..2**64-1); env ``i``'s later
    ///         episodes draw their seeds from a stream seeded by ``seeds[i]``.
    ///
    /// Returns:
    ///     numpy.ndarray: The first observations, float32, shape ``(N, D)``.
    ///
    /// Raises:
    ///     ValueError: ``seeds`` does not have N entries, or a machine refuses the reset's signal
    ///         values.
    ///     OverflowError: A seed is negative or does not fit 64 bits.
    fn reset<'py>(&mut self, py: Python<'py>, seeds: Vec<u64>) -> PyResult<Bound<'py, PyArray2<f32>>> {
        if seeds.len() != self.slots.len() {
            return Err(PyValueError::new_err(format!(
                "expected {} seeds (one per env), found {}",
                self.slots.len(),
                seeds.len()
            )));
        }
        let d = self.observation_len;
        let mut buffer = vec![0.0f32; self.slots.len() * d];
        let (slots, pool) = (&mut self.slots, &self.pool);
        let reset = |((slot, out), &seed): ((&mut Slot, &mut [f32]), &u64)| -> Result<(), Failure> {
            slot.reset(seed)?;
            out.copy_from_slice(slot.env.observation());
            Ok(())
        };
        py.detach(|| match pool {
            Some(pool) => pool.install(|| {
                (slots.par_iter_mut())
                    .zip(buffer.par_chunks_mut(d))
                    .zip(seeds.par_iter())
                    .try_for_each(reset)
            }),
            None => (slots.iter_mut())
                .zip(buffer.chunks_mut(d))
                .zip(seeds.iter())
                .try_for_each(reset),
        })
        .map_err(raise)?;
        self.observations(py, buffer)
    }

    /// Steps env ``i`` with ``actions[i]``, or resets it if its episode ended on the previous step.
    ///
    /// Args:
    ///     actions (numpy.ndarray): int64, shape ``(N,)``: each env's action index, in
    ///         ``0..num_actions``.
    ///
    /// Returns:
    ///     tuple: ``(observations, rewards, terminated, truncated, phases, primary)``, numpy arrays:
    ///     float32 ``(N, D)``, float32 ``(N,)``, bool ``(N,)``, bool ``(N,)``, int64 ``(N,)`` (each
    ///     machine's phase index after the step) and float64 ``(N,)`` (each task's primary metric so
    ///     far in the episode).
    ///
    /// Raises:
    ///     TypeError: ``actions`` is not a 1-D int64 array.
    ///     ValueError: ``actions`` does not have N entries, or an action is negative or out of range.
    ///     RewardMachineError: A machine's step fails (a signal is NaN or infinite).
    fn step<'py>(&mut self, py: Python<'py>, actions: &Bound<'py, PyAny>) -> PyResult<Batch<'py>> {
        let actions: PyReadonlyArray1<'py, i64> = actions.extract().map_err(|_| {
            PyTypeError::new_err(format!(
                "actions must be a 1-D integer array of {} entries (one per env)",
                self.slots.len()
            ))
        })?;
        let n = self.slots.len();
        if actions.len() != n {
            return Err(PyValueError::new_err(format!(
                "expected {n} actions (one per env), found {}",
                actions.len()
            )));
        }
        let actions = actions.as_array().to_vec();
        let d = self.observation_len;
        let mut buffer = vec![0.0f32; n * d];
        let mut results: Vec<Option<Result<SlotStep, Failure>>> = (0..n).map(|_| None).collect();
        let (slots, pool, threads) = (&mut self.slots, &self.pool, self.threads);
        py.detach(|| {
            let claims = Claims::new(slots, &mut buffer, &actions, &mut results, d, threads);
            match pool {
                Some(pool) => pool.in_place_scope(|scope| {
                    for thread in 1..threads {
                        let claims = &claims;
                        scope.spawn(move |_| claims.step_all(thread));
                    }
                    claims.step_all(0);
                }),
                None => claims.step_all(0),
            }
        });
        let outcomes: Vec<SlotStep> = (results.into_iter())
            .map(|r| r.unwrap_or(Err(Failure::Invalid("an env was not stepped".to_string()))))
            .collect::<Result<_, _>>()
            .map_err(raise)?;
        let rewards: Vec<f32> = outcomes.iter().map(|o| o.reward).collect();
        let terminated: Vec<bool> = outcomes.iter().map(|o| o.terminated).collect();
        let truncated: Vec<bool> = outcomes.iter().map(|o| o.truncated).collect();
        let phases: Vec<i64> = outcomes.iter().map(|o| o.phase).collect();
        let primary: Vec<f64> = outcomes.iter().map(|o| o.primary).collect();
        Ok((
            self.observations(py, buffer)?,
            rewards.into_pyarray(py),
            terminated.into_pyarray(py),
            truncated.into_pyarray(py),
            phases.into_pyarray(py),
            primary.into_pyarray(py),
        ))
    }
}
