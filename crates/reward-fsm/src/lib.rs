//! reward-fsm: crate under construction.
