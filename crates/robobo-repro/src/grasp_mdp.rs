//! Where seed 000's three pieces meet: the grasp environment, a bound reward machine and the tabular
//! learner's [`agent::FiniteMdp`] contract (as `shaped_task.rs` does for the DQN).
//!
//! The learner's state is `grasp state * phases + phase`: the machine's phase is part of what the
//! learner sees, so a design that splits a state into two phases has more states. An attempt ends when
//! the grasp environment ends it or a machine's terminal condition fires. Each step costs its robot time
//! (the grasp model's seconds) plus the reward's computation time (`reward_seconds`, charged once per
//! machine step); an attempt cut short by the machine also pays the time the arm needs to get back.

use agent::{FiniteMdp, MdpStep};
use reward_fsm::{BoundMachine, Machine, StepError};
use robobo_sim::{GraspEnv, GraspOutcome, GraspTask, SimError};

/// Why a grasp step failed.
#[derive(Debug, thiserror::Error)]
pub enum GraspMdpError {
    /// The grasp model refused the step (action out of range, step after the end).
    #[error("grasp model: {0}")]
    Grasp(#[from] SimError),
    /// The reward machine refused the signals.
    #[error("reward machine: {0}")]
    Machine(#[from] StepError),
    /// Binding the machine to the grasp signals failed (a signal the grasp model lacks).
    #[error("{0}")]
    Bind(#[from] reward_fsm::Error),
}

/// One traced step, for tests and reports.
#[derive(Debug, Clone, PartialEq)]
pub struct TracedStep {
    /// The action taken.
    pub action: usize,
    /// The machine's phase before the step.
    pub phase: String,
    /// The reward paid.
    pub reward: f64,
    /// The rule that fired, if any.
    pub transition: Option<String>,
    /// The terminal condition that ended the attempt, or `task` when the grasp model ended it.
    pub end: Option<String>,
}

/// The grasp task seen through a reward machine, as a finite MDP.
#[derive(Debug)]
pub struct GraspMdp {
    env: GraspEnv,
    machine: BoundMachine,
    phases: usize,
    reward_seconds: f64,
    ended: bool,
    last: Option<TracedStep>,
}

impl GraspMdp {
    /// Binds `machine` to the grasp task's signals. `reward_seconds` is charged per step for computing the
    /// reward; `gamma` is the learner's discount (used by the machine only for potential-based shaping).
    pub fn new(
        task: &GraspTask,
        machine: &Machine,
        gamma: f64,
        reward_seconds: f64,
    ) -> Result<Self, GraspMdpError> {
        let env = GraspEnv::new(task);
        let bound = machine.bind(env.signal_names(), gamma)?;
        Ok(GraspMdp {
            phases: bound.num_phases(),
            env,
            machine: bound,
            reward_seconds,
            ended: true,
            last: None,
        })
    }

    /// The grasp environment.
    pub fn env(&self) -> &GraspEnv {
        &self.env
    }

    /// The bound machine.
    pub fn machine(&self) -> &BoundMachine {
        &self.machine
    }

    /// The last step, traced.
    pub fn last_step(&self) -> Option<&TracedStep> {
        self.last.as_ref()
    }

    fn state(&self) -> usize {
        self.env.state() * self.phases + self.machine.phase()
    }
}

impl FiniteMdp for GraspMdp {
    type Error = GraspMdpError;

    fn num_states(&self) -> usize {
        self.env.task().num_states() * self.phases
    }

    fn num_actions(&self) -> usize {
        self.env.task().num_actions()
    }

    fn reset(&mut self, seed: u64) -> Result<usize, Self::Error> {
        self.env.reset(seed);
        self.machine.reset_with(self.env.signals())?;
        self.ended = false;
        self.last = None;
        Ok(self.state())
    }

    fn step(&mut self, action: usize) -> Result<MdpStep, Self::Error> {
        let phase = self.machine.phase_name().to_string();
        let grasp = self.env.step(action)?;
        let outcome = self.machine.step(self.env.signals())?;
        let reward = outcome.reward;
        let transition = outcome.transition.map(|t| t.name.to_string());
        let machine_end = outcome.termination.map(|t| t.reason.to_string());
        let mut cost = grasp.seconds + self.reward_seconds;
        let end = match (machine_end, grasp.terminated) {
            (Some(reason), _) => {
                cost += self.env.seconds_to_restart();
                Some(reason)
            }
            (None, true) => Some("task".to_string()),
            (None, false) => None,
        };
        let done = end.is_some();
        self.ended = done;
        self.last = Some(TracedStep {
            action,
            phase,
            reward,
            transition,
            end,
        });
        Ok(MdpStep {
            state: self.state(),
            reward,
            done,
            cost,
        })
    }

    fn cost_to_restart(&self) -> f64 {
        if self.ended {
            0.0
        } else {
            self.env.seconds_to_restart()
        }
    }
}

/// One exploitation attempt with a fixed policy: its outcome, pressure and speed levels, and robot time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Attempt {
    /// How the lift went (`None` if the machine ended the attempt before the lift).
    pub outcome: Option<GraspOutcome>,
    /// The pressure level chosen.
    pub pressure: usize,
    /// The speed level chosen (`None` if no lift was made).
    pub speed: Option<usize>,
    /// Seconds from the start to the object being up (close + lift), or to giving up.
    pub pickup_seconds: f64,
    /// Seconds of the whole attempt, the arm's return included.
    pub total_seconds: f64,
}

/// Plays one attempt from `seed` with `policy` (the learner's state to action).
pub fn play(
    mdp: &mut GraspMdp,
    seed: u64,
    policy: impl Fn(usize) -> usize,
) -> Result<Attempt, GraspMdpError> {
    let mut state = mdp.reset(seed)?;
    let (mut pressure, mut speed) = (0, None);
    let mut total = 0.0;
    for step in 0..3 {
        let action = policy(state);
        match step {
            0 => pressure = action,
            1 => speed = Some(action),
            _ => {}
        }
        let result = mdp.step(action)?;
        total += result.cost - mdp.reward_seconds;
        if result.done {
            break;
        }
        state = result.state;
    }
    let task = mdp.env.task();
    let pickup_seconds = match speed {
        Some(level) => task.close_seconds + task.lift_height / task.speed_levels[level],
        None => task.close_seconds,
    };
    Ok(Attempt {
        outcome: mdp.env.outcome(),
        pressure,
        speed,
        pickup_seconds,
        total_seconds: total,
    })
}
