//! Reproductions of the source papers' studies, on top of the runner, one module each: `robobo-lab repro seed000`
//! ([`seed000`]: the tabular study of competing rewards, with its grasp MDP, complexity measurement,
//! statistics and plots), `repro seed001` ([`seed001`]: grid presets through the grid's runner, then its
//! own report step), `repro seed002` ([`seed002`]: tables from finished grids), `repro learned-push-home`
//! ([`learned_push_home`]: a machine inferred from milestone episodes against RF3) and `repro
//! reward-machines` ([`reward_machines`]: the reference implementation of reward machines' office world,
//! [`office`], with agent's tabular Q-learner and counterfactual experience) and `repro jirp` ([`jirp`]:
//! the office world's machine learned together with the policy from counterexamples).

//!
//! The command line runs them (`robobo-lab repro ...`); each study's options struct derives
//! `clap::Args`, so that the binary reuses its flags. [`ReproError`] is the studies' one error type.
//!
//! # Example
//!
//! The office world's task 1 (coffee, then the office) solved exactly: its optimal policy and the
//! average reward per step of an epsilon-greedy agent around it, the normaliser of the reference
//! implementation's curves.
//!
//! ```
//! use robobo_repro::office::{office_machine, optimal_arps};
//!
//! let machine = office_machine("t1", None)?;
//! let optimal = optimal_arps(&machine, 0.9, 0.1, 1000)?;
//! assert!(optimal.greedy_steps > 1 && optimal.start_value > 0.0);
//! assert!(optimal.arps > 0.0 && optimal.arps < 1.0 / optimal.greedy_steps as f64);
//! # Ok::<(), robobo_repro::ReproError>(())
//! ```

#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used, clippy::panic))]
#![deny(missing_docs)]

pub mod complexity;
mod error;
mod grasp_mdp;
pub mod jirp;
pub mod learned_push_home;
pub mod office;
mod outputs;
pub mod reward_machines;
pub mod robustness;
pub mod seed000;
pub mod seed001;
pub mod seed002;
pub mod stats;

pub use self::error::ReproError;
pub use self::grasp_mdp::{Attempt, GraspMdp, GraspMdpError, TracedStep, play};
pub use self::seed000::{
    Comparison, Design, DesignSummary, EVAL_SEED_BASE, Seed000Options, Seed000Report, SweepRow, TrialResult,
    markdown, run_seed000, run_trial,
};
