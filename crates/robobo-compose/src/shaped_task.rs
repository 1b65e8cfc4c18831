//! The one place the simulator and a reward machine meet: a Robobo task whose reward comes from a reward
//! machine, seen by a learner as an [`rl_env::Environment`].

use std::time::{Duration, Instant};

use reward_fsm::{BoundMachine, EpisodeStats, Machine};
use robobo_sim::{Env, EpisodeMetrics, Task};

use crate::error::{Error, Result};

/// How the last episode ended, for the per-episode CSV.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub enum EpisodeEnd {
    /// The episode has not ended.
    #[default]
    Running,
    /// The task's own end (`terminated`), with who said so: `task` or the machine's terminal name.
    Terminated(String),
    /// A time limit (`truncated`), with who said so.
    Truncated(String),
}

impl std::fmt::Display for EpisodeEnd {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            EpisodeEnd::Running => write!(f, "running"),
            EpisodeEnd::Terminated(why) => write!(f, "terminated:{why}"),
            EpisodeEnd::Truncated(why) => write!(f, "truncated:{why}"),
        }
    }
}

/// Everything an episode's end has to say, handed out once by [`ShapedTask::episode_summary`] (as
/// Gymnasium's `RecordEpisodeStatistics` puts an episode's statistics into `info` at its end): the task's
/// metrics, which do not depend on the reward; the machine's statistics (its exact shaped return, each
/// term's sum, steps per phase, rules fired); and how the episode ended.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeSummary {
    /// The simulator's task metrics.
    pub metrics: EpisodeMetrics,
    /// The reward machine's per-episode statistics.
    pub machine: EpisodeStats,
    /// How the episode ended.
    pub end: EpisodeEnd,
}

/// Where a [`ShapedTask`]'s time went, summed over every reset and step since it was built: the
/// simulator (physics, sensors, camera, the observation handed to the agent) and the reward machine.
/// Measured with [`Instant`] (the monotonic clock, read in user space), as the `agent` crate measures
/// its `TrainingTimes`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct StepTimes {
    /// The simulator's resets and steps, and assembling the observation.
    pub simulate: Duration,
    /// The reward machine's resets and steps.
    pub machine: Duration,
}

/// A simulated Robobo task with a bound reward machine. Each step the simulator moves, the machine reads
/// the simulator's signal table and pays the reward; the episode ends when either says so (the task's own
/// end or a machine's terminal condition; a time limit only truncates). With `phase_observation` the
/// machine's one-hot phase (after the step) is appended to the observation.
pub struct ShapedTask {
    env: Env,
    machine: BoundMachine,
    phase_observation: bool,
    observation: Vec<f32>,
    /// `(frames, height, width)` when the observation is the camera's stacked frames and nothing else.
    image: Option<(usize, usize, usize)>,
    /// The task file, for errors.
    origin: String,
    end: EpisodeEnd,
    times: StepTimes,
    /// Counterfactual experience, when asked for ([`ShapedTask::with_counterfactuals`]).
    crm: Option<Crm>,
}

/// The buffers of counterfactual experience: the machine's outcome from every phase, the simulator's
/// observation before the step, and the experiences handed to the agent.
struct Crm {
    outcomes: Vec<reward_fsm::Counterfactual>,
    previous: Vec<f32>,
    observation: Vec<f32>,
    next_observation: Vec<f32>,
    experiences: rl_env::Counterfactuals,
}

impl ShapedTask {
    /// Binds `machine` to `task`'s signals, with the learner's discount `gamma` for potential-based shaping.
    /// A signal the machine reads that the task does not provide is an error naming it.
    pub fn new(task: &Task, machine: &Machine, gamma: f64, phase_observation: bool) -> Result<Self> {
        let env = Env::new(task).map_err(|source| Error::Sim {
            context: task.origin.clone(),
            cause: source,
        })?;
        let bound = machine
            .bind(env.signal_names(), gamma)
            .map_err(|source| Error::Machine {
                context: format!("binding {} to task {}", machine.origin(), task.origin),
                cause: source,
            })?;
        let len = env.observation_len() + if phase_observation { bound.num_phases() } else { 0 };
        let image = task.pixel_shape().filter(|&(c, h, w)| c * h * w == len);
        let mut shaped = Self {
            env,
            machine: bound,
            phase_observation,
            observation: vec![0.0; len],
            image,
            origin: task.origin.clone(),
            end: EpisodeEnd::Running,
            crm: None,
            times: StepTimes::default(),
        };
        shaped.refresh_observation();
        Ok(shaped)
    }

    /// Offers counterfactual experience (CRM) to the agent: every step, the step as seen from each of the
    /// machine's phases (the simulator's observation before the step with that phase's one-hot, that
    /// phase's reward from `BoundMachine::evaluate_from_every_phase`, the observation after the step with
    /// the phase it leads to, and whether the task or that phase's terminal ends the episode), the real
    /// step included. Needs the phase observed (`phase_observation`), else an error.
    pub fn with_counterfactuals(mut self) -> Result<Self> {
        if !self.phase_observation {
            return Err(Error::Invalid(format!(
                "counterfactual experience needs the machine's phase in the observation \
                 (phase_observation: true) on task {}",
                self.origin
            )));
        }
        let len = self.observation.len();
        self.crm = Some(Crm {
            outcomes: vec![reward_fsm::Counterfactual::default(); self.machine.num_phases()],
            previous: Vec::with_capacity(len),
            observation: vec![0.0; len],
            next_observation: vec![0.0; len],
            experiences: rl_env::Counterfactuals::new(len),
        });
        Ok(self)
    }

    /// `(frames, height, width)` when the observation is the camera's stacked frames and nothing else
    /// (a task whose `observation` is just `Pixels`, without the phase one-hot): the shape a network with
    /// convolutions reads; `None` for any other observation.
    pub fn image_shape(&self) -> Option<(usize, usize, usize)> {
        self.image
    }

    /// The task file this task was built from, for messages.
    pub fn origin(&self) -> &str {
        &self.origin
    }

    /// The simulator, for its metrics and rendering.
    pub fn sim(&self) -> &Env {
        &self.env
    }

    /// The bound machine, for its per-episode statistics and names.
    pub fn machine(&self) -> &BoundMachine {
        &self.machine
    }

    /// The task metrics of the current episode, which do not depend on the reward.
    pub fn metrics(&self) -> EpisodeMetrics {
        self.env.episode_metrics()
    }

    /// Where this task's time went so far (see [`StepTimes`]).
    pub fn step_times(&self) -> StepTimes {
        self.times
    }

    /// How the current episode ended, if it has.
    pub fn end(&self) -> &EpisodeEnd {
        &self.end
    }

    /// The current episode's summary: read it when the episode has ended.
    pub fn episode_summary(&self) -> EpisodeSummary {
        EpisodeSummary {
            metrics: self.env.episode_metrics(),
            machine: self.machine.episode_stats().clone(),
            end: self.end.clone(),
        }
    }

    fn refresh_observation(&mut self) {
        let sim = self.env.observation();
        self.observation[..sim.len()].copy_from_slice(sim);
        if self.phase_observation {
            // The slice has exactly num_phases entries by construction; the call cannot fail.
            let _ = self.machine.phase_one_hot(&mut self.observation[sim.len()..]);
        }
    }
}

impl rl_env::Environment for ShapedTask {
    type Error = Error;

    fn counterfactuals(&self) -> Option<&rl_env::Counterfactuals> {
        self.crm.as_ref().map(|c| &c.experiences)
    }

    fn observation_len(&self) -> usize {
        self.observation.len()
    }

    fn num_actions(&self) -> usize {
        self.env.num_actions()
    }

    fn reset(&mut self, seed: u64) -> Result<(), Self::Error> {
        let started = Instant::now();
        self.env.reset(seed);
        let machine = Instant::now();
        let reset = self.machine.reset_with(self.env.signals());
        let observing = Instant::now();
        reset?;
        self.end = EpisodeEnd::Running;
        self.refresh_observation();
        self.times.machine += observing - machine;
        self.times.simulate += (machine - started) + observing.elapsed();
        Ok(())
    }

    fn observation(&self) -> &[f32] {
        &self.observation
    }

    fn step(&mut self, action: usize) -> Result<rl_env::EnvStep, Self::Error> {
        let sim_len = self.env.observation_len();
        if let Some(crm) = &mut self.crm {
            crm.previous.clear();
            crm.previous.extend_from_slice(&self.observation[..sim_len]);
        }
        let started = Instant::now();
        let sim = self.env.step(action)?;
        let machine = Instant::now();
        if let Some(crm) = &mut self.crm {
            self.machine.evaluate_from_every_phase_ending(
                self.env.signals(),
                sim.terminated,
                &mut crm.outcomes,
            )?;
            crm.experiences.clear();
            let now = self.env.observation();
            for (phase, outcome) in crm.outcomes.iter().enumerate() {
                crm.observation[..sim_len].copy_from_slice(&crm.previous);
                crm.next_observation[..sim_len].copy_from_slice(now);
                for (i, (o, n)) in crm.observation[sim_len..]
                    .iter_mut()
                    .zip(&mut crm.next_observation[sim_len..])
                    .enumerate()
                {
                    *o = f32::from(u8::from(i == phase));
                    *n = f32::from(u8::from(i == outcome.next_phase));
                }
                let terminated =
                    sim.terminated || outcome.termination == Some(reward_fsm::TerminalKind::Terminated);
                crm.experiences.push(
                    &crm.observation,
                    outcome.reward as f32,
                    &crm.next_observation,
                    terminated,
                )?;
            }
        }
        // The task's own end is a terminal state: its potential is 0 (a time limit keeps it).
        let outcome = self.machine.step_ending(self.env.signals(), sim.terminated);
        let decided = Instant::now();
        self.times.simulate += machine - started;
        self.times.machine += decided - machine;
        let outcome = outcome?;
        let reward = outcome.reward as f32;
        let machine_end = outcome
            .termination
            .map(|t| (outcome.terminated(), t.reason.to_string()));
        let terminated = sim.terminated || outcome.terminated();
        let truncated = !terminated && (sim.truncated || outcome.truncated());
        self.end = match (terminated, truncated) {
            (true, _) if sim.terminated => EpisodeEnd::Terminated("task".into()),
            (true, _) => EpisodeEnd::Terminated(machine_end.map(|(_, why)| why).unwrap_or_default()),
            (false, true) if sim.truncated => EpisodeEnd::Truncated("time_limit".into()),
            (false, true) => EpisodeEnd::Truncated(machine_end.map(|(_, why)| why).unwrap_or_default()),
            _ => EpisodeEnd::Running,
        };
        self.refresh_observation();
        self.times.simulate += decided.elapsed();
        Ok(rl_env::EnvStep {
            reward,
            terminated,
            truncated,
        })
    }
}

#[cfg(test)]
mod tests {
    use rl_env::Environment;

    use super::*;

    /// The task's own end is a terminal state, whose potential is 0 (Ng et al. 1999): with a constant
    /// potential Phi = 2 and no terms, every step pays `gamma Phi - Phi = -0.02` except the one that
    /// terminates the task, which pays `0 - Phi = -2`, so that the shaped return telescopes to `-Phi(s_0)`
    /// up to the discount, with no bonus of `gamma Phi(s_T)` for ending.
    #[test]
    fn the_tasks_own_end_has_potential_zero() {
        let task = Task::from_path(
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/tasks/touch_any.ron"),
        )
        .unwrap();
        let machine = Machine::from_source(
            r#"Machine(
                name: "constant_potential",
                signals: {"collided": Bool},
                initial: "only",
                phases: [Phase(name: "only", potential: "2.0", terms: [
                    Term(name: "nothing", weight: 0.0, expr: "collided"),
                ])],
            )"#,
            "constant_potential.ron",
        )
        .unwrap();
        let gamma = 0.99;
        let mut env = ShapedTask::new(&task, &machine, gamma, false).unwrap();
        let mut terminated_episodes = 0;
        for seed in 0..10 {
            env.reset(seed).unwrap();
            loop {
                // Straight ahead: into the block or a wall well within the time limit.
                let step = env.step(0).unwrap();
                let expected = if step.terminated { -2.0 } else { gamma * 2.0 - 2.0 };
                assert!(
                    (f64::from(step.reward) - expected).abs() < 1e-6,
                    "seed {seed}: reward {} (terminated {}), expected {expected}",
                    step.reward,
                    step.terminated
                );
                if step.terminated || step.truncated {
                    terminated_episodes += usize::from(step.terminated);
                    break;
                }
            }
        }
        assert!(
            terminated_episodes >= 5,
            "only {terminated_episodes} of 10 episodes ended by the task"
        );
    }
}
