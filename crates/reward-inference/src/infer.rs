//! The search: sizes from 1 up, the first satisfiable one decoded into a machine and checked.

use std::time::Instant;

use reward_fsm::Machine;

use crate::clique;
use crate::encode::{self, Attempt, Solved};
use crate::episode::Episode;
use crate::error::Error;
use crate::machine::{Action, Table};
use crate::options::InferenceOptions;
use crate::sample::{self, Sample};

/// A machine inferred from episodes: the smallest that explains them.
#[derive(Debug, Clone)]
pub struct Inferred {
    machine: Machine,
    table: Table,
    ron: String,
    attempts: Vec<Attempt>,
}

impl Inferred {
    /// The machine, loaded in reward-fsm: phases `u0` (initial) to `u<n-1>`, one `Bool` signal per label
    /// (named as the labels). Bound with [`Machine::bind`] and stepped over an episode's labels (1.0
    /// for a label that holds, 0.0 for one that does not), it pays every step's reward (the smallest
    /// reward of its group under the tolerance) and reports `terminated()` exactly on the steps that
    /// were terminated.
    pub fn machine(&self) -> &Machine {
        &self.machine
    }

    /// The machine, by value.
    pub fn into_machine(self) -> Machine {
        self.machine
    }

    /// The number of states: the fewest of any machine that explains the episodes.
    pub fn states(&self) -> usize {
        self.table.states()
    }

    /// Every size tried, in increasing order up to [`Self::states`] (the last one, satisfiable). The
    /// first is the number of prefix-tree nodes found to be told apart pairwise by the episodes (some
    /// sequence of label sets read after both gives different rewards or endings): each needs a state
    /// of its own, so smaller sizes are impossible without solving.
    pub fn attempts(&self) -> &[Attempt] {
        &self.attempts
    }

    /// The machine as reward-fsm's RON (what [`Self::machine`] was loaded from), for a `.ron` file.
    pub fn to_ron(&self) -> &str {
        &self.ron
    }

    /// The machine in the reference's text format (Toro Icarte et al.), for a `.txt` file: states 0
    /// (initial) to n - 1, terminal state n, one `(u, v, 'formula', ConstantRewardFunction(r))` line per
    /// pair of states, where every formula is a disjunction of exact label sets except each state's
    /// self-loop, which covers all the label sets that do not leave it (so no step falls off the
    /// machine). [`Machine::from_reference_str`] loads it into a machine that steps as [`Self::machine`].
    ///
    /// Fails with [`Error::NotReferenceFormat`] where the format cannot express the machine: a label
    /// name that is not a single letter, or two rewards on one pair of states (the reference keeps one
    /// reward per pair, and a state's transitions into terminal states all share one).
    pub fn to_reference_text(&self) -> Result<String, Error> {
        self.table.to_reference_text()
    }

    /// The solved table, for the writers of other modules.
    pub(crate) fn table(&self) -> &Table {
        &self.table
    }
}

/// Infers a machine with the fewest states that explains the episodes.
///
/// `labels` are the label names, in the order of the machine's signals; every step names the labels
/// that held on it. The machine reads label sets exactly: a transition is taken on one set of true
/// labels (the conjunction of those and the negation of the others). From the initial state, over
/// every episode, the machine pays each step's reward (within [`InferenceOptions::reward_tolerance`])
/// and ends the episode (a `Terminated` terminal) exactly on the steps marked terminated; on no
/// other. A label set that the episodes never read in a state (in particular one that never occurs)
/// stays there and pays the reward that the state's other self-loops pay when they all pay the same
/// one, else 0.
///
/// Sizes are tried in increasing order up to [`InferenceOptions::max_states`], each as one SAT problem
/// (see [`Attempt`] for what each cost); the first satisfiable one is the result. The first size tried
/// is a lower bound: the number of nodes of the episodes' prefix tree found to be pairwise told apart
/// by the episodes (1 when none are), every smaller size being impossible (Heule & Verwer's clique
/// bound for DFA identification).
///
/// # Errors
///
/// Every [`Error`] but [`Error::NotReferenceFormat`]: bad input (found before any solving: label names,
/// unknown labels, rewards, early terminations, inconsistent episodes, no step at all), no machine within
/// the state bound, or a time or conflict limit run out.
pub fn infer<S: AsRef<str>>(
    episodes: &[Episode],
    labels: &[S],
    options: &InferenceOptions,
) -> Result<Inferred, Error> {
    let start = Instant::now();
    sample::check_options(options)?;
    let sample = sample::build(episodes, labels, options.reward_tolerance)?;
    let deadline = options.time_limit.map(|limit| start + limit);
    // Nodes told apart pairwise need as many states: smaller sizes are not tried.
    let apart = clique::clique(&sample.tree);
    let mut attempts = Vec::new();
    let mut conflicts = 0u64;
    for n in apart.len().max(1)..=options.max_states {
        let stopped = || match (options.time_limit, options.conflict_limit) {
            (Some(limit), _) if deadline.is_some_and(|d| Instant::now() >= d) => {
                Error::TimeLimit { limit, tried: n }
            }
            (_, Some(limit)) => Error::ConflictLimit { limit, tried: n },
            (Some(limit), None) => Error::TimeLimit { limit, tried: n },
            (None, None) => Error::Internal {
                message: format!("the solver stopped at {n} states without a limit"),
            },
        };
        if deadline.is_some_and(|d| Instant::now() >= d) {
            return Err(stopped());
        }
        let left = options
            .conflict_limit
            .map(|limit| limit.saturating_sub(conflicts));
        let stays = options
            .stay_on_empty
            .then(|| sample.label_sets.iter().position(|&m| m == 0))
            .flatten();
        let (solved, attempt) = encode::solve(
            &sample,
            n,
            options.symmetry_breaking,
            stays,
            &apart,
            deadline,
            left,
        );
        conflicts += attempt.conflicts;
        attempts.push(attempt);
        match solved {
            Solved::Unsat => continue,
            Solved::Stopped => return Err(stopped()),
            Solved::Sat { targets } => {
                let table = decode(&sample, n, &targets);
                let ron = table.to_ron();
                let machine = Machine::from_ron_str(&ron, "<inferred>").map_err(|e| Error::Internal {
                    message: format!("the inferred machine's RON does not load: {e}"),
                })?;
                check(&machine, episodes, &sample, options.reward_tolerance)?;
                return Ok(Inferred {
                    machine,
                    table,
                    ron,
                    attempts,
                });
            }
        }
    }
    Err(Error::StateBound {
        max_states: options.max_states,
    })
}

/// The machine a solution describes: the transitions the episodes take, walked from the root.
fn decode(sample: &Sample, n: usize, targets: &[usize]) -> Table {
    let sets = sample.label_sets.len();
    let tree = &sample.tree;
    let mut actions: Vec<Vec<(u64, Action)>> = vec![Vec::new(); n];
    let mut state = vec![0usize; tree.nodes()];
    // Nodes are numbered breadth first, so a node's state is known before its edges are read.
    for v in 0..tree.nodes() {
        let p = state[v];
        for edge in &tree.edges[v] {
            let output = sample.outputs[edge.output];
            let target = targets[p * sets + edge.label_set];
            state[edge.child] = target;
            let mask = sample.label_sets[edge.label_set];
            if actions[p].iter().all(|(m, _)| *m != mask) {
                actions[p].push((
                    mask,
                    Action {
                        target: if output.terminated { p } else { target },
                        reward: sample.rewards[output.reward],
                        terminated: output.terminated,
                    },
                ));
            }
        }
    }
    for list in &mut actions {
        list.sort_by_key(|(m, _)| *m);
    }
    Table {
        labels: sample.labels.clone(),
        actions,
    }
}

/// Steps the loaded machine over every episode: the solver's answer is only returned when the machine
/// reproduces every reward and termination.
fn check(machine: &Machine, episodes: &[Episode], sample: &Sample, tolerance: f64) -> Result<(), Error> {
    let internal = |message: String| Error::Internal { message };
    let labels = &sample.labels;
    let mut bound = machine
        .bind(labels, 1.0)
        .map_err(|e| internal(format!("the inferred machine does not bind: {e}")))?;
    let mut values = vec![0.0; labels.len()];
    for (e, episode) in episodes.iter().enumerate() {
        bound.reset();
        for (s, step) in episode.steps.iter().enumerate() {
            for (value, label) in values.iter_mut().zip(labels) {
                *value = if step.labels.contains(label) { 1.0 } else { 0.0 };
            }
            let outcome = bound.step(&values).map_err(|err| {
                internal(format!("episode {e}, step {s}: the machine fails to step: {err}"))
            })?;
            if !sample::same_reward(outcome.reward, step.reward, tolerance)
                || outcome.terminated() != step.terminated
            {
                return Err(internal(format!(
                    "episode {e}, step {s}: the machine pays {} (terminated: {}), the episode {} (terminated: {})",
                    outcome.reward,
                    outcome.terminated(),
                    step.reward,
                    step.terminated
                )));
            }
        }
    }
    Ok(())
}
