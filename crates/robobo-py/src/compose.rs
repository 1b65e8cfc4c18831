//! The one module of the binding that uses the composition's Rust API (`robobo_compose`): the scenario
//! lookup (`Scenarios`) and the composition of a task with a reward machine (`ShapedTask`). Everything
//! else in the binding sees only [`Composed`] and the functions here, so a change of that API is adapted
//! here alone.

use reward_fsm::{BoundMachine, Machine};
use rl_env::Environment;
use robobo_compose::{Kind, Scenarios, ShapedTask};
use robobo_sim::{Env, Task};

/// Why composing or stepping failed, split by the Python exception it becomes.
#[derive(Debug)]
pub enum Failure {
    /// A reward machine's own error (its text names `file:line:column`): `RewardMachineError`.
    Machine(String),
    /// Anything else (an unknown name listing the valid ones, a task file's error, a bad action): `ValueError`.
    Invalid(String),
}

impl Failure {
    fn of(error: robobo_compose::Error) -> Failure {
        match error {
            robobo_compose::Error::Machine { .. } => Failure::Machine(error.to_string()),
            // A step's machine error reads as the machine's own message, as a bind error does.
            robobo_compose::Error::MachineStep(step) => Failure::Machine(step.to_string()),
            other => Failure::Invalid(other.to_string()),
        }
    }
}

/// Names are looked up in `./scenarios` (which overrides a name) and then among the files built into the
/// module, as the command line does.
fn scenarios() -> Scenarios {
    Scenarios::new("scenarios")
}

/// The arena task names (built in and local), sorted: the task files robobo-sim's `Env` plays (seed 000's
/// grasp model has its own loader and is not one).
pub fn task_names() -> Vec<String> {
    let scenarios = scenarios();
    scenarios
        .names(Kind::Task)
        .into_iter()
        .filter(|name| {
            scenarios
                .resolve(Kind::Task, name)
                .is_ok_and(|path| Task::from_path(&path).is_ok())
        })
        .collect()
}

/// The reward machine names (built in and local), sorted.
pub fn reward_names() -> Vec<String> {
    scenarios().names(Kind::Reward)
}

/// The arena task `name_or_path` (a name or a `.ron` path).
pub fn load_task(name_or_path: &str) -> Result<Task, Failure> {
    let path = scenarios()
        .resolve(Kind::Task, name_or_path)
        .map_err(Failure::of)?;
    Task::from_path(&path).map_err(|e| Failure::Invalid(e.to_string()))
}

/// The reward machine `name_or_path` (a name, a `.ron` path or a reference-format `.txt` path).
pub fn load_machine(name_or_path: &str) -> Result<Machine, Failure> {
    let path = scenarios()
        .resolve(Kind::Reward, name_or_path)
        .map_err(Failure::of)?;
    Machine::from_path(&path).map_err(|e| Failure::Machine(e.to_string()))
}

/// What one step of a [`Composed`] gave.
#[derive(Debug, Clone, Copy)]
pub struct Step {
    /// The shaped reward.
    pub reward: f32,
    /// The task's end or a machine's `Terminated` condition.
    pub terminated: bool,
    /// The time limit or a machine's `Truncated` condition (never together with `terminated`).
    pub truncated: bool,
}

/// A task with a bound reward machine, composed by `robobo_compose::ShapedTask`.
pub struct Composed {
    inner: ShapedTask,
    /// Each term's reward of the last step (the change of the machine's per-episode term sums).
    last_terms: Vec<f64>,
}

impl Composed {
    /// Binds `machine` to `task` (a signal the machine reads that the task lacks is refused here), with
    /// `gamma` for potential-based shaping and the one-hot phase appended with `phase_observation`.
    pub fn new(task: &Task, machine: &Machine, gamma: f64, phase_observation: bool) -> Result<Self, Failure> {
        let inner = ShapedTask::new(task, machine, gamma, phase_observation).map_err(Failure::of)?;
        let last_terms = vec![0.0; machine.term_names().len()];
        Ok(Composed { inner, last_terms })
    }

    /// Starts an episode from `seed`.
    pub fn reset(&mut self, seed: u64) -> Result<(), Failure> {
        self.last_terms.fill(0.0);
        self.inner
            .reset(seed)
            .map_err(|e| Failure::Invalid(e.to_string()))
    }

    /// One step with action index `action`.
    pub fn step(&mut self, action: usize) -> Result<Step, Failure> {
        self.last_terms
            .copy_from_slice(&self.inner.machine().episode_stats().term_sums);
        let step = self.inner.step(action).map_err(Failure::of)?;
        let sums = &self.inner.machine().episode_stats().term_sums;
        for (last, sum) in self.last_terms.iter_mut().zip(sums) {
            *last = sum - *last;
        }
        Ok(Step {
            reward: step.reward,
            terminated: step.terminated,
            truncated: step.truncated,
        })
    }

    /// The observation (with the one-hot phase appended when asked).
    pub fn observation(&self) -> &[f32] {
        self.inner.observation()
    }

    /// The number of actions.
    pub fn num_actions(&self) -> usize {
        self.inner.num_actions()
    }

    /// The simulator.
    pub fn sim(&self) -> &Env {
        self.inner.sim()
    }

    /// The bound machine.
    pub fn machine(&self) -> &BoundMachine {
        self.inner.machine()
    }

    /// Each term's reward of the last step, indexed like the machine's term names.
    pub fn last_terms(&self) -> &[f64] {
        &self.last_terms
    }

    /// How the episode ended: `running`, `terminated:<who>` or `truncated:<who>`.
    pub fn end(&self) -> String {
        self.inner.end().to_string()
    }
}
