//! The reward-fsm integration tests, in one binary (faster links).

#[path = "suite/malformed.rs"]
mod malformed;
