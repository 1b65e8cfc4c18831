//! Helpers shared by the tests: the crate's synthetic machines (the generators) under short names, and
//! tracing a reward-fsm machine over an episode.

use reward_fsm::Machine;
use reward_inference::Episode;
pub use reward_inference::synthetic::{Entry, SplitMix64 as Rng, SyntheticMachine as Mealy};

/// Steps the machine over the episode with reward-fsm (`labels` in the order the machine was bound to):
/// every step's reward and whether it terminated.
pub fn trace(machine: &Machine, labels: &[String], episode: &Episode) -> Vec<(f64, bool)> {
    let mut bound = machine.bind(labels, 0.99).unwrap();
    bound.reset();
    episode
        .steps
        .iter()
        .map(|step| {
            let values: Vec<f64> = labels
                .iter()
                .map(|l| if step.labels.contains(l) { 1.0 } else { 0.0 })
                .collect();
            // A step after the machine ended the episode fails: NaN marks it (equal to no reward).
            match bound.step(&values) {
                Ok(outcome) => (outcome.reward, outcome.terminated()),
                Err(_) => (f64::NAN, true),
            }
        })
        .collect()
}

/// The episode's own rewards and terminations.
pub fn recorded(episode: &Episode) -> Vec<(f64, bool)> {
    episode.steps.iter().map(|s| (s.reward, s.terminated)).collect()
}
