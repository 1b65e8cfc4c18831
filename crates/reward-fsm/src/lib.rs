//! Reward shaping as a state machine declared in RON.
//!
//! A reward machine reads a stream of named signals (numbers and booleans) from an environment and pays
//! a reward per step that depends on the phase it is in. The file declares:
//!
//! - **signals**, typed `Number` or `Bool`; binding to an environment checks that each is provided;
//! - **phases**, each with weighted reward **terms** (expressions) and an optional **potential**;
//! - **transitions** out of a phase, in priority order, with a guard, an optional dwell (the guard must
//!   hold that many consecutive steps) and bonus; phases may pay a bonus `on_enter`;
//! - **fallbacks**: from a set of phases, when a guard holds, go to a phase; checked first;
//! - **terminals**: `Terminated` (the task's end) or `Truncated` (a time limit), with a reward, in every
//!   phase or in listed ones.
//!
//! The file format and the expression grammar: [`file_format`] (the crate's `FORMAT.md`).
//!
//! # Semantics of one step
//!
//! [`BoundMachine::step`] with the machine in phase P:
//!
//! 1. every signal the machine reads must be finite (else [`StepError::NonFiniteSignal`], naming it);
//! 2. the stateful helpers (`prev`, `delta`, `ema`) are updated, whatever the phase; `episode_step` and
//!    `steps_in_phase` count this step (both are 1 on the first step of an episode);
//! 3. P's terms are paid: component `i` gets `weight * value` (a boolean term counts 1 or 0);
//! 4. P's terminal conditions are checked in order; the first that holds ends the episode with its
//!    reward, and no rule fires;
//! 5. otherwise the fallbacks that apply to P (in file order), then P's own transitions (in file order):
//!    the first whose guard has held for `dwell` consecutive steps fires. At most one rule fires per step;
//!    none: the machine stays. Dwell counters restart when the phase changes;
//! 6. a fired rule pays its `bonus` plus the entered phase's `on_enter`;
//! 7. with potentials, shaping pays `gamma * Phi(next) - Phi(current)` (Ng, Harada & Russell 1999):
//!    Phi(next) is the potential of the phase after the step on this step's signals, and 0 if the step
//!    *terminated* (not if it truncated); Phi(current) is the one computed on the previous step (or by
//!    [`BoundMachine::reset_with`]; 0 after a plain [`BoundMachine::reset`]). Phases without a potential
//!    have Phi = 0. The discounted shaped return therefore differs from the unshaped one by exactly
//!    `gamma^T * Phi(s_T) - Phi(s_0)`, which does not depend on the policy;
//! 8. `reward = sum(terms) + bonus + terminal reward + shaping`.
//!
//! Division by a value that is zero at run time gives 0. Evaluation never allocates, never looks a name
//! up, and cannot loop: expressions are compiled at load to flat programs over a register file.
//!
//! # Example
//!
//! ```
//! use reward_fsm::{Machine, TerminalKind};
//!
//! let machine = Machine::from_ron_str(r#"
//!     Machine(
//!         signals: { "distance": Number, "touching": Bool },
//!         initial: "seek",
//!         phases: [
//!             Phase(
//!                 name: "seek",
//!                 terms: [Term(name: "progress", weight: 10.0, expr: "-delta(distance)")],
//!                 transitions: [Transition(name: "arrived", to: "hold", when: "touching", bonus: 1.0)],
//!             ),
//!             Phase(name: "hold", terms: [Term(name: "holding", weight: 0.5, expr: "touching")]),
//!         ],
//!         terminals: [Terminal(name: "held", kind: Terminated, when: "steps_in_phase >= 2", reward: 5.0, phases: ["hold"])],
//!     )"#, "<example>")?;
//!
//! // The environment's signals, in its own order (it may have more than the machine reads).
//! let mut bound = machine.bind(&["touching", "speed", "distance"], 0.99)?;
//! bound.reset_with(&[0.0, 0.0, 2.0])?;
//!
//! let step = bound.step(&[0.0, 0.3, 1.5])?; // 0.5 closer: progress pays 10 * 0.5
//! assert_eq!(step.reward, 5.0);
//! let step = bound.step(&[1.0, 0.3, 1.5])?; // touching: transition "arrived" pays its bonus
//! assert_eq!((step.reward, step.transition.map(|t| t.name)), (1.0, Some("arrived")));
//! let step = bound.step(&[1.0, 0.0, 1.5])?; // first step in "hold"
//! assert_eq!(step.reward, 0.5);
//! let step = bound.step(&[1.0, 0.0, 1.5])?; // second: the terminal condition fires
//! assert_eq!(step.reward, 0.5 + 5.0);
//! assert_eq!(step.termination.map(|t| (t.kind, t.reason)), Some((TerminalKind::Terminated, "held")));
//! assert_eq!(bound.episode_stats().term_sums, vec![5.0, 1.0]);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! # Machines from the literature, traces and automatic shaping
//!
//! [`Machine::from_reference_str`] (and [`Machine::from_path`] on a `.txt` file) reads the text format of
//! the reference implementation of reward machines (Toro Icarte et al., JAIR 2022) without evaluating
//! anything; each proposition becomes a `Bool` signal, each state a phase `u<id>`. [`Semantics`] chooses
//! the reference's code or its comments where they disagree (FORMAT.md lists the places).
//! `shaping: Automatic(gamma: ...)` in RON, or [`ImportOptions::automatic_shaping`], computes every
//! phase's potential by value iteration over the phase graph ([`Machine::automatic_potentials`]).
//! Stepping a bound machine through recorded signals gives a trace (what `robobo-lab trace` writes as
//! CSV): the phases before and after, the reward and its parts, and the rule or terminal that fired.
//!
//! ```
//! use reward_fsm::{Counterfactual, ImportOptions, Machine, Semantics};
//!
//! // The reference's office-world task 4: visit a, b, c and d in order (d pays 1); never touch n.
//! let text = "0 # initial state
//! [4] # terminal state
//! (0,0,'!a&!n',ConstantRewardFunction(0))
//! (0,1,'a&!n',ConstantRewardFunction(0))
//! (1,1,'!b&!n',ConstantRewardFunction(0))
//! (1,2,'b&!n',ConstantRewardFunction(0))
//! (2,2,'!c&!n',ConstantRewardFunction(0))
//! (2,3,'c&!n',ConstantRewardFunction(0))
//! (3,3,'!d&!n',ConstantRewardFunction(0))
//! (3,4,'d&!n',ConstantRewardFunction(1))";
//! let options = ImportOptions::default().with_semantics(Semantics::Reference).with_automatic_shaping(Some(0.9));
//! let machine = Machine::from_reference_str(text, "office_t4.txt", &options)?;
//! // v = 0.729, 0.81, 0.9, 1 by value iteration; Phi = -v.
//! let phi = machine.automatic_potentials().unwrap_or_default();
//! assert!((phi[0] + 0.729).abs() < 1e-12 && (phi[3] + 1.0).abs() < 1e-12);
//!
//! // A recorded table: the signals a, b, c, d, n of each step.
//! let names = ["a", "b", "c", "d", "n"];
//! let rows = [[1.0, 0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0, 0.0]];
//! let mut bound = machine.bind(&names, 0.9)?;
//! let mut trace = Vec::new();
//! for row in &rows {
//!     let step = bound.step(row)?;
//!     let phases: Vec<&str> = machine.phase_names().collect();
//!     let fired = step.transition.map_or("", |t| t.name);
//!     trace.push(format!("{} -> {} {fired} {:.3}", phases[step.phase], phases[step.next_phase], step.reward));
//! }
//! // Progress along the optimal path pays 0.9 * Phi(next) - Phi(u) = 0; staying pays 0.1 * v(u).
//! assert_eq!(trace, ["u0 -> u1 u0_to_u1 0.000", "u1 -> u1  0.081", "u1 -> u2 u1_to_u2 0.000"]);
//!
//! // Counterfactual outcomes of one step from every phase (for CRM), with names and term rewards.
//! let mut out = vec![Counterfactual::default(); bound.num_phases()];
//! bound.evaluate_from_every_phase(&[0.0, 0.0, 0.0, 1.0, 0.0], &mut out)?;
//! let from_u3 = bound.counterfactual(3)?;
//! assert_eq!(from_u3.termination.map(|t| t.reason), Some("u3_to_u4"));
//! assert!((from_u3.reward - 2.0).abs() < 1e-12); // 1 + 0.9 * 0 - (-1)
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
#![deny(missing_docs)]
#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used, clippy::panic))]

mod bound;
mod compile;
mod error;
mod expr;
mod locate;
mod machine;
mod reference;
mod spec;

#[doc = include_str!("../FORMAT.md")]
pub mod file_format {}

/// The README's example, compiled and run as a doctest.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
struct ReadmeDoctests;

pub use bound::{
    BoundMachine, Counterfactual, CounterfactualOutcome, EpisodeStats, StepOutcome, Termination,
    TransitionTaken,
};
pub use compile::RuleKind;
pub use error::{Error, ErrorKind, StepError, Warning, WarningKind};
pub use expr::{Expression, ExpressionSyntaxError};
pub use machine::{Graph, GraphPhase, GraphRule, GraphTerminal, Machine};
pub use reference::{ImportOptions, Semantics};
pub use spec::{SignalType, TerminalKind};
