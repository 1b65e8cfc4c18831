//! One run's [`TimeBreakdown`]: where its wall time went, part by part.

use serde::{Deserialize, Serialize};

/// Where one run's wall time went, in seconds. The training loop's parts are measured where they happen
/// (the simulator and the reward machine by the composed task, acting, the replay buffer and the
/// gradient steps by the agent) with the monotonic clock; `other_s` is what no timer covered (setting
/// the run up and writing `config.ron`, the episode loop and its bookkeeping): the run's wall time
/// minus the other parts. `result.json`, written last, is not counted.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct TimeBreakdown {
    /// The simulator's resets and steps during training, with the observation handed to the agent.
    pub simulate_s: f64,
    /// The reward machine's resets and steps during training.
    pub reward_machine_s: f64,
    /// Choosing the training episodes' epsilon-greedy actions.
    pub act_s: f64,
    /// Storing transitions and sampling batches.
    pub replay_s: f64,
    /// Gradient steps and target network updates.
    pub update_s: f64,
    /// The greedy evaluation episodes after training (frames of the GIF included).
    pub evaluation_s: f64,
    /// Writing `episodes.csv`, the checkpoint and the GIF (encoding included).
    pub output_s: f64,
    /// The rest of the run's wall time.
    pub other_s: f64,
    /// The training steps the training parts cover.
    pub train_steps: u64,
}

/// The parts of a [`TimeBreakdown`], in the order of its fields and of every table: `(name, seconds)`.
pub const TIME_PARTS: [&str; 8] = [
    "simulate",
    "reward_machine",
    "act",
    "replay",
    "update",
    "evaluation",
    "output",
    "other",
];

impl TimeBreakdown {
    /// The seconds of each part, in the order of [`TIME_PARTS`].
    pub fn seconds(&self) -> [f64; 8] {
        [
            self.simulate_s,
            self.reward_machine_s,
            self.act_s,
            self.replay_s,
            self.update_s,
            self.evaluation_s,
            self.output_s,
            self.other_s,
        ]
    }

    /// The sum of the parts: the run's wall time.
    pub fn total_s(&self) -> f64 {
        self.seconds().iter().sum()
    }

    /// The training loop's measured parts (simulate, reward machine, act, replay, update) per training
    /// step, in microseconds; `None` without steps.
    pub fn training_us_per_step(&self) -> Option<f64> {
        let parts = self.simulate_s + self.reward_machine_s + self.act_s + self.replay_s + self.update_s;
        (self.train_steps > 0).then(|| parts * 1e6 / self.train_steps as f64)
    }

    /// The part-by-part sum of `self` and `other`.
    pub fn plus(&self, other: &TimeBreakdown) -> TimeBreakdown {
        TimeBreakdown {
            simulate_s: self.simulate_s + other.simulate_s,
            reward_machine_s: self.reward_machine_s + other.reward_machine_s,
            act_s: self.act_s + other.act_s,
            replay_s: self.replay_s + other.replay_s,
            update_s: self.update_s + other.update_s,
            evaluation_s: self.evaluation_s + other.evaluation_s,
            output_s: self.output_s + other.output_s,
            other_s: self.other_s + other.other_s,
            train_steps: self.train_steps + other.train_steps,
        }
    }
}
