//! The reward-inference integration tests, in one binary (faster links).

#[path = "suite/common.rs"]
mod common;
#[path = "suite/consistency.rs"]
mod consistency;
#[path = "suite/minimality.rs"]
mod minimality;
