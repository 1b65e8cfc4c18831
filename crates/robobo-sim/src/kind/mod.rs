//! Task kinds: what each one means. A kind decides its own end (`terminated`), its success, its primary
//! metric and unit, and what its task file must provide; each lives in its own module here, and
//! [`task_kinds!`] registers it in [`TaskKind`], one line per kind.
//!
//! Adding a kind: a module with a unit struct implementing [`Rules`], and a line in the registration
//! below. The signal table ([`crate::SIGNAL_NAMES`]) is the same for every kind, so a reward machine binds
//! to any task by signal name.

mod avoid;
mod collect;
mod explore;
mod push_home;
mod touch;

use serde::Deserialize;

use crate::metrics::EpisodeMetrics;
use crate::task::Task;
use crate::world::BlockContact;

/// What one agent step did, as far as a kind's end and success depend on it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct StepFacts {
    /// The first contact with the block during the step, and with which part of the robot.
    pub contact: Option<BlockContact>,
    /// The robot touched a wall or obstacle during the step.
    pub collided: bool,
    /// No food is left in the arena.
    pub all_food_collected: bool,
    /// The block lies in the target area.
    pub delivered: bool,
}

/// The rules of one task kind.
pub(crate) trait Rules: Sync {
    /// The primary metric's name and unit, e.g. `("distance_without_collision", "m")`.
    fn primary_metric(&self) -> (&'static str, &'static str);

    /// Whether this step ends the task (`terminated`); a kind with a success outcome records it in
    /// `success` (kept across the episode, false after a reset).
    fn step(&self, facts: &StepFacts, success: &mut bool) -> bool;

    /// The primary metric of the episode so far (higher is better).
    fn primary(&self, metrics: &EpisodeMetrics, success: bool) -> f64;

    /// The secondary metric's name and unit, for a kind that reports one beside the primary.
    fn secondary_metric(&self) -> Option<(&'static str, &'static str)> {
        None
    }

    /// The secondary metric of the episode so far (higher is better), for a kind that has one.
    fn secondary(&self, _metrics: &EpisodeMetrics) -> Option<f64> {
        None
    }

    /// What a task of this kind must provide beyond the common rules: the field at fault and why.
    fn requires(&self, _task: &Task) -> Result<(), (&'static str, &'static str)> {
        Ok(())
    }
}

/// Declares [`TaskKind`] (as task files name it) and its rules: one line per kind.
macro_rules! task_kinds {
    ($($(#[$doc:meta])* $variant:ident => $rules:expr,)*) => {
        /// Which task a scenario is: decides the task's own end (`terminated`), its success and its
        /// primary metric (see each kind's module under `kind/`).
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
        pub enum TaskKind {
            $($(#[$doc])* $variant,)*
        }

        impl TaskKind {
            pub(crate) fn rules(self) -> &'static dyn Rules {
                match self {
                    $(TaskKind::$variant => &$rules,)*
                }
            }
        }
    };
}

task_kinds! {
    /// Move without touching walls or obstacles; never terminates, only truncates at the time limit.
    /// Primary metric: distance travelled without collision (m).
    Avoid => avoid::Avoid,
    /// Explore a walled arena without touching anything; never terminates, only truncates at the time
    /// limit. Primary metric: cells of the 10 cm coverage grid visited without contact (cells);
    /// secondary: distance travelled without collision (m).
    Explore => explore::Explore,
    /// Collect the green food blocks; terminates when all are collected. Primary metric: food collected.
    Collect => collect::Collect,
    /// Push the red block into the green target area; terminates when it is delivered.
    /// Primary metric: delivered (0 or 1).
    PushHome => push_home::PushHome,
    /// Seed 001's first goal: touch the red block with any part of the robot. Terminates on the first
    /// contact (success) or on touching a wall or obstacle (failure). Primary metric: success (0 or 1).
    TouchAny => touch::Touch { front_only: false },
    /// Seed 001's second goal: touch the red block with the front (the pusher, or the body's front face)
    /// only. Terminates on the first contact, a success only if it was with the front, or on touching a
    /// wall or obstacle. Primary metric: success (0 or 1).
    TouchFront => touch::Touch { front_only: true },
}

impl TaskKind {
    /// The primary metric's name and unit, e.g. `("distance_without_collision", "m")`.
    pub fn primary_metric(self) -> (&'static str, &'static str) {
        self.rules().primary_metric()
    }

    /// The secondary metric's name and unit, for a kind that reports one (explore:
    /// `("distance_without_collision", "m")`), else `None`.
    pub fn secondary_metric(self) -> Option<(&'static str, &'static str)> {
        self.rules().secondary_metric()
    }
}
