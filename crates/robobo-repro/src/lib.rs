//! Reproductions of the source papers' studies, on top of the runner, one module each: `robobo-lab repro seed000`
//! ([`seed000`]: the tabular study of competing rewards, with its grasp MDP, complexity measurement,
//! statistics and plots), `repro seed001` ([`seed001`]: grid presets through the grid's runner, then its
//! own report step), `repro seed002` ([`seed002`]: tables from finished grids) and `repro
//! reward-machines` ([`reward_machines`]: the reference implementation of reward machines' office world,
//! [`office`], with agent's tabular Q-learner and counterfactual experience).

#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used, clippy::panic))]

pub mod complexity;
mod error;
mod grasp_mdp;
pub mod office;
pub mod reward_machines;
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
