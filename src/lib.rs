//! robobo-lab: the experiment runner that composes `reward-fsm`, `robobo-sim` and `agent`.
//!
//! The binary `robobo-lab` is a thin layer over this library: it parses arguments, calls into these
//! modules and reports errors.

pub mod bench;
pub mod report;
