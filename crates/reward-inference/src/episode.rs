//! The input: episodes of labelled, rewarded steps.

/// One step of an episode: the labels that held on it, the reward it paid, and whether the task ended
/// the episode on it.
#[derive(Debug, Clone, PartialEq)]
pub struct Step {
    /// The names of the labels (propositions) that were true on this step, in any order; every name
    /// must be one of the label names given to [`crate::infer`]. A name given twice counts once.
    pub labels: Vec<String>,
    /// The reward paid on this step.
    pub reward: f64,
    /// Whether the task ended the episode on this step (Gymnasium's `terminated`). Only an episode's last
    /// step can be; an episode whose last step is not terminated is a recording that stopped there
    /// (a time limit, the end of a log), after which the task would have gone on.
    pub terminated: bool,
}

impl Step {
    /// A step that does not end the episode: `Step::new(&["a"], 0.0)`, `Step::new(&[], 0.0)`.
    pub fn new(labels: &[&str], reward: f64) -> Step {
        Step {
            labels: labels.iter().map(|l| l.to_string()).collect(),
            reward,
            terminated: false,
        }
    }

    /// A step on which the task ended the episode.
    pub fn terminating(labels: &[&str], reward: f64) -> Step {
        Step {
            terminated: true,
            ..Step::new(labels, reward)
        }
    }
}

/// An episode: its steps from the start, in order.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Episode {
    /// The steps; the first one is taken from the machine's initial state.
    pub steps: Vec<Step>,
}

impl Episode {
    /// An episode of these steps.
    pub fn new(steps: Vec<Step>) -> Episode {
        Episode { steps }
    }
}

impl From<Vec<Step>> for Episode {
    fn from(steps: Vec<Step>) -> Episode {
        Episode { steps }
    }
}
