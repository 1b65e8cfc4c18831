//! A simulated Robobo task composed with a reward machine: what the command line, the runner, the
//! reproductions and the Python binding build an experiment from.
//!
//! - [`Scenarios`] finds scenario files by name ([`Kind`]: tasks, reward machines, agents, grid
//!   presets): `collect` means `scenarios/tasks/collect.ron`. The repository's `scenarios/` directory is
//!   built into the crate, so names resolve from any directory; a local `scenarios/` overrides a name.
//! - [`ShapedTask`] is the one place `robobo-sim` and `reward-fsm` meet: each step it steps the
//!   simulator, hands the simulator's signal table to the bound machine, and gives a learner the
//!   observation (with the machine's one-hot phase appended when asked), the shaped reward and the end
//!   (the task's or the machine's), as an [`rl_env::Environment`]. With
//!   [`ShapedTask::with_counterfactuals`] it also offers the step seen from every phase (CRM).
//! - [`EpisodeSummary`] is what an episode's end has to say: the task's metrics (which do not depend on
//!   the reward), the machine's statistics, and how it ended ([`EpisodeEnd`]).
//! - [`Error`] is the crate's one error type; its messages name the file, and where it can the line,
//!   column and field at fault.
//!
//! No learner is compiled in: building a DQN for a task is the runner's (`robobo_runner::new_agent`).
//!
//! # Example
//!
//! ```
//! use reward_fsm::Machine;
//! use rl_env::Environment;
//! use robobo_compose::{Kind, Scenarios, ShapedTask};
//! use robobo_sim::Task;
//!
//! // Built-in names resolve from any directory.
//! let scenarios = Scenarios::new("scenarios");
//! let task = Task::from_path(scenarios.resolve(Kind::Task, "collect")?)?;
//! let machine = Machine::from_path(scenarios.resolve(Kind::Reward, "observation")?)?;
//!
//! let mut env = ShapedTask::new(&task, &machine, 0.99, true)?;
//! env.reset(7)?;
//! let mut steps = 0;
//! loop {
//!     let step = env.step(steps % env.num_actions())?;
//!     steps += 1;
//!     if step.terminated || step.truncated {
//!         break;
//!     }
//! }
//! let summary = env.episode_summary();
//! assert_eq!(summary.machine.steps, steps as u64);
//! assert!(summary.end.to_string().starts_with("terminated") || summary.end.to_string().starts_with("truncated"));
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used, clippy::panic))]
#![deny(missing_docs)]

mod error;
mod scenarios;
mod shaped_task;

pub use error::{Error, Result, read_text};
pub use scenarios::{Kind, Scenarios, stem};
pub use shaped_task::{EpisodeEnd, EpisodeSummary, ShapedTask, StepTimes};

/// The repository README's Rust blocks, run as doctests so that its quick start stays true.
#[cfg(doctest)]
#[doc = include_str!("../../../README.md")]
pub struct ReadmeDoctests;
