//! `robobo-lab bench inference`: how long inferring a minimal reward machine takes
//! ([`reward_inference::infer`]) against the number of episodes, the states of the machine behind
//! them and the number of labels, on reward-inference's synthetic machines, and the largest sparse
//! task solved within a minute.
//!
//! Two families ([`reward_inference::synthetic::SyntheticMachine`]):
//! - `task`: a sequence task as in the office world (each state waits for its own label, the last one
//!   pays 1 and ends the episode, a hazard label ends it paying 0), read on grid-world walks (no label
//!   on half of the steps): sparse rewards, the hard case, since states differ only in what they wait
//!   for;
//! - `random`: uniformly random machines (rewards 0 or 1, 2% of transitions ending the episode) read on
//!   random label sets: states are told apart within a step or two.
//!
//! Every figure is the median wall time of the whole `infer` call (building the encodings and solving
//! every size tried) over the runs, each on the same episodes (drawn once from a fixed seed). The
//! largest-case figure grows the task's states at 5 labels and 500 walks until one inference takes more
//! than 60 s (the time limit), once: it is a bound, not a timing.

use std::time::{Duration, Instant};

use reward_inference::synthetic::{SplitMix64, SyntheticMachine};
use reward_inference::{Episode, InferenceOptions, infer};

use crate::{Error, Figure, Result, median_result};

/// One measured case.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Case {
    /// `true` for the sparse sequence task on walks, `false` for a random machine on random label sets.
    pub task: bool,
    /// The generator's states.
    pub states: usize,
    /// Its labels.
    pub labels: usize,
    /// Episodes drawn.
    pub episodes: usize,
    /// The longest episode (lengths are uniform in `1..=max_length`).
    pub max_length: usize,
}

impl Case {
    const fn task(states: usize, labels: usize, episodes: usize, max_length: usize) -> Case {
        Case {
            task: true,
            states,
            labels,
            episodes,
            max_length,
        }
    }

    const fn random(states: usize, labels: usize, episodes: usize, max_length: usize) -> Case {
        Case {
            task: false,
            states,
            labels,
            episodes,
            max_length,
        }
    }

    /// The figure's name: `inference <family>_<states>s_<labels>l_<episodes>e`.
    pub fn name(&self) -> String {
        let family = if self.task { "task" } else { "random" };
        format!(
            "inference {family}_{}s_{}l_{}e",
            self.states, self.labels, self.episodes
        )
    }

    /// The case's labels and episodes, drawn from a seed of its own.
    pub fn sample(&self, seed: u64) -> (Vec<String>, Vec<Episode>) {
        let mut rng = SplitMix64(seed);
        let machine = if self.task {
            SyntheticMachine::task(&mut rng, self.states, self.labels)
        } else {
            SyntheticMachine::random(&mut rng, self.states, self.labels, &[0.0, 1.0], 0.02)
        };
        let episodes = if self.task {
            machine.walks(&mut rng, self.episodes, self.max_length)
        } else {
            machine.episodes(&mut rng, self.episodes, self.max_length)
        };
        (machine.labels, episodes)
    }
}

/// The sweeps: episodes (task, 3 states, 3 labels), states (task at 4 labels; random at 3 labels),
/// labels (task, 4 states).
pub const CASES: [Case; 14] = [
    Case::task(3, 3, 100, 40),
    Case::task(3, 3, 1_000, 40),
    Case::task(3, 3, 10_000, 40),
    Case::task(3, 4, 300, 60),
    Case::task(4, 4, 300, 60),
    Case::task(5, 4, 300, 60),
    Case::task(4, 3, 300, 60),
    Case::task(4, 5, 300, 60),
    Case::task(4, 6, 300, 60),
    Case::random(4, 3, 1_000, 20),
    Case::random(8, 3, 1_000, 20),
    Case::random(12, 3, 2_000, 30),
    Case::random(16, 3, 3_000, 30),
    Case::random(20, 3, 5_000, 40),
];

/// The median seconds of `runs` inferences of `case` (after a warm-up), and the states found.
pub fn time_case(case: &Case, runs: usize, limit: Duration) -> Result<(f64, usize)> {
    let (labels, episodes) = case.sample(seed_of(case));
    let options = InferenceOptions {
        max_states: 32,
        time_limit: Some(limit),
        ..Default::default()
    };
    let mut states = 0;
    let seconds = median_result(runs, || {
        let start = Instant::now();
        let inferred = infer(&episodes, &labels, &options).map_err(inference_error(case))?;
        states = inferred.states();
        Ok(start.elapsed().as_secs_f64())
    })?;
    Ok((seconds, states))
}

/// Whether `error` is inference's time limit running out.
fn is_time_limit(error: &Error) -> bool {
    matches!(error, Error::Inference(reward_inference::Error::TimeLimit { .. }))
}

/// The seed a case's episodes are drawn from.
fn seed_of(case: &Case) -> u64 {
    1000 + case.states as u64 * 31 + case.labels as u64
}

fn inference_error(case: &Case) -> impl Fn(reward_inference::Error) -> Error + '_ {
    move |e| match e {
        reward_inference::Error::TimeLimit { .. } => Error::Inference(e),
        e => Error::Invalid(format!("{}: {e}", case.name())),
    }
}

/// The largest number of states of the sparse task (5 labels, 500 walks of up to 60 steps) whose
/// inference finishes within `limit`, trying 3, 4, ... up to `max_states`; 0 when even 3 does not.
pub fn largest_within(limit: Duration, max_states: usize) -> Result<usize> {
    let mut largest = 0;
    for states in 3..=max_states {
        let case = Case::task(states, 5, 500, 60);
        let (labels, episodes) = case.sample(seed_of(&case));
        let options = InferenceOptions {
            max_states: 32,
            time_limit: Some(limit),
            ..Default::default()
        };
        match infer(&episodes, &labels, &options) {
            Ok(_) => largest = states,
            Err(reward_inference::Error::TimeLimit { .. }) => break,
            Err(e) => return Err(inference_error(&case)(e)),
        }
    }
    Ok(largest)
}

/// Every case (one past the minute is printed as 60 in the unit `s_time_limit_reached`), then the
/// largest task within a minute.
pub fn run(runs: usize) -> Result<Vec<Figure>> {
    let mut figures = Vec::new();
    let limit = Duration::from_secs(60);
    for case in &CASES {
        // A case past the limit is printed as the limit, in a unit that says so.
        match time_case(case, runs, limit) {
            Ok((seconds, _)) => figures.push(Figure::new(case.name(), seconds, "s")),
            Err(e) if is_time_limit(&e) => {
                figures.push(Figure::new(
                    case.name(),
                    limit.as_secs_f64(),
                    "s_time_limit_reached",
                ));
            }
            Err(e) => return Err(e),
        }
    }
    figures.push(Figure::new(
        "inference largest_task_within_60s",
        largest_within(Duration::from_secs(60), 12)? as f64,
        "states",
    ));
    Ok(figures)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_small_case_is_timed_and_recovers_its_size() {
        let case = Case::task(3, 3, 200, 40);
        let (seconds, states) = time_case(&case, 3, Duration::from_secs(30)).unwrap();
        assert!(seconds > 0.0 && seconds < 30.0, "{seconds}");
        assert_eq!(states, 3);
        assert_eq!(case.name(), "inference task_3s_3l_200e");
        // The same seed draws the same episodes.
        assert_eq!(case.sample(5), case.sample(5));
    }

    #[test]
    fn a_time_limit_ends_the_search_for_the_largest_case() {
        // Nothing finishes in a microsecond: no size counts.
        assert_eq!(largest_within(Duration::from_micros(1), 4).unwrap(), 0);
    }
}
