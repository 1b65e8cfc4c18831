//! Passive inference of a minimal reward machine from labelled episodes.
//!
//! A reward machine here is a Mealy machine over label sets: in each state, the set of labels
//! (propositions) true on a step decides the reward paid, whether the episode ends, and the next state.
//! [`infer`] takes episodes, each a sequence of [`Step`]s (the labels that held, the reward, whether the
//! task ended the episode there), and returns the machine with the fewest states that, traced from its
//! initial state over every episode, pays every step's reward and ends exactly on the terminated steps
//! (Xu et al., "Joint Inference of Reward Machines and Policies for Reinforcement Learning", ICAPS 2020).
//!
//! - **Input**: [`Episode`]s of [`Step`]s, and the ordered list of label names (the machine's signals).
//!   Rewards within [`InferenceOptions::reward_tolerance`] are one output symbol.
//! - **Search**: the number of states grows until a SAT encoding (batsat, a pure-Rust CDCL solver) is
//!   satisfiable: transition and output variables per state and label set that occurs, and a state per
//!   node of the episodes' prefix tree, with the states numbered by their first visit in breadth-first
//!   order so that no candidate is searched twice. It starts from 1, or from the number of prefix-tree
//!   nodes that the episodes tell apart pairwise (each needs its own state). [`InferenceOptions`] bounds
//!   the states, the time and the solver's conflicts.
//! - **Output**: [`Inferred`]: a [`reward_fsm::Machine`] to bind and step, its RON
//!   ([`Inferred::to_ron`]) and, where the format can say it, the reference's text format of reward
//!   machines ([`Inferred::to_reference_text`]), for `.ron` and `.txt` files.
//! - **Comparison**: [`first_difference`] searches the product of two machines, from their initial
//!   phases ([`first_difference_from`]: from any two) over a set of label sets ([`every_label_set`]),
//!   for a shortest sequence on which they pay differently or end differently: `None` means they are
//!   the same reward function there.
//! - **Synthetic data**: [`synthetic`] draws machines with known minimal sizes and their episodes, for
//!   tests and for `robobo-lab bench inference`.
//! - **Grounding**: [`Grounding`] defines each label as a boolean expression over an environment's
//!   signals; its [`Labeller`] labels recorded signal values, and [`Inferred::to_grounded_ron`] writes
//!   the machine over those signals, to bind to the environment itself.
//! - **Errors**: one [`Error`] type: episodes that contradict each other (named by both indices and
//!   the step), a label not in the list, an empty input, a state bound or a time or conflict limit
//!   reached (with the largest size tried).
//!
//! Transitions are on exact label sets: a state's transition on {a} is taken when a holds and every
//! other label does not. A label set never read in a state stays in it, paying the reward of the
//! state's other self-loops when they all pay the same, else 0.
//!
//! # The machine in reward-fsm's terms
//!
//! State p is phase `u<p>` (`u0` initial); every label is a `Bool` signal of its own name. A move to
//! another state is a transition whose bonus is the step's reward; staying pays through a term
//! `self_loop` (weight the reward, expression the label sets that stay); ending the episode is a
//! `Terminated` terminal of the phase with the step's reward. The guards are disjoint, so exactly one
//! of them applies on a step, and [`reward_fsm::BoundMachine::step`] pays exactly the step's reward
//! and reports `terminated()` exactly where the episodes ended. The reference text
//! ([`Inferred::to_reference_text`]) maps onto the same phases, rules and terminals when read with
//! [`reward_fsm::Machine::from_reference_str`] (its default, the reference's own semantics).
//!
//! # Cost
//!
//! Each size is one SAT problem of about (prefix-tree nodes) x (states)^2 clauses. Machines whose
//! states the episodes tell apart within a step or two (random rewards) are found in seconds from tens
//! of thousands of steps and up to about 16 states; tasks with sparse rewards (only the goal pays) need
//! long suffixes to tell states apart and are much harder: a 6-state sequence task takes seconds to
//! tens of seconds. [`InferenceOptions::time_limit`] and [`InferenceOptions::conflict_limit`] bound the
//! search; `robobo-lab bench inference` measures it (docs/benchmarks.md).
//!
//! # Example: "a, then b, pays 1"
//!
//! ```
//! use reward_inference::{Episode, InferenceOptions, Step, infer};
//!
//! let labels = ["a", "b"];
//! let (a, b, none): (&[&str], &[&str], &[&str]) = (&["a"], &["b"], &[]);
//! let episodes: Vec<Episode> = [
//!     // b after a pays 1 and ends the episode...
//!     vec![Step::new(a, 0.0), Step::terminating(b, 1.0)],
//!     vec![Step::new(b, 0.0), Step::new(a, 0.0), Step::terminating(b, 1.0)],
//!     vec![Step::new(none, 0.0), Step::new(a, 0.0), Step::new(none, 0.0), Step::terminating(b, 1.0)],
//!     vec![Step::new(a, 0.0), Step::new(a, 0.0), Step::terminating(b, 1.0)],
//!     // ...and pays nothing before a (recordings that stopped).
//!     vec![Step::new(b, 0.0), Step::new(b, 0.0), Step::new(none, 0.0)],
//!     vec![Step::new(none, 0.0), Step::new(b, 0.0)],
//! ]
//! .into_iter()
//! .map(Episode::new)
//! .collect();
//! let inferred = infer(&episodes, &labels, &InferenceOptions::default())?;
//! assert_eq!(inferred.states(), 2);
//! // The start and the state after a are told apart by b (0, or 1 and the end): 2 states at least,
//! // and 2 are enough.
//! let sizes: Vec<(usize, Option<bool>)> = inferred.attempts().iter().map(|a| (a.states, a.satisfiable)).collect();
//! assert_eq!(sizes, [(2, Some(true))]);
//!
//! // Traced with reward-fsm over an episode it was not given (a label's signal is 1.0 when it holds).
//! let mut bound = inferred.machine().bind(&labels, 0.99)?;
//! let mut outcomes = Vec::new();
//! for signals in [[0.0, 1.0], [1.0, 0.0], [0.0, 0.0], [0.0, 1.0]] {
//!     let step = bound.step(&signals)?;
//!     outcomes.push((step.reward, step.terminated()));
//! }
//! assert_eq!(outcomes, [(0.0, false), (0.0, false), (0.0, false), (1.0, true)]);
//!
//! // The reference's text format: states 0 and 1, terminal state 2; each self-loop covers every label
//! // set that does not leave the state, including {a, b}, which no episode shows.
//! assert_eq!(
//!     inferred.to_reference_text()?,
//!     "0 # initial state\n[2] # terminal state\n\
//!      (0,1,'a&!b',ConstantRewardFunction(0.0))\n\
//!      (0,0,'!a|a&b',ConstantRewardFunction(0.0))\n\
//!      (1,2,'!a&b',ConstantRewardFunction(1.0))\n\
//!      (1,1,'!a&!b|a',ConstantRewardFunction(0.0))\n"
//! );
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used, clippy::panic))]
#![deny(missing_docs)]

mod clique;
mod encode;
mod episode;
mod equivalence;
mod error;
mod ground;
mod infer;
mod machine;
mod options;
mod sample;
pub mod synthetic;

pub use encode::Attempt;
pub use episode::{Episode, Step};
pub use equivalence::{Difference, Output, every_label_set, first_difference, first_difference_from};
pub use error::Error;
pub use ground::{Grounding, Labeller};
pub use infer::{Inferred, infer};
pub use options::InferenceOptions;
