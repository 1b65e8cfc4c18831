//! The root integration tests: one binary (faster links on two cores), one module per concern.

mod cli_reference;
mod export;
mod fuzz;
mod grid;
mod learn_machine;
mod learned_push_home;
mod located;
mod merge;
mod report;
mod reward_machines;
mod scenarios;
mod seed000;
mod seed001;
