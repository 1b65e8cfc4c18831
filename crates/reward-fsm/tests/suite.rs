//! The reward-fsm integration tests, in one binary (faster links).

#[path = "suite/common.rs"]
mod common;
#[path = "suite/machine.rs"]
mod machine;
#[path = "suite/malformed.rs"]
mod malformed;
#[path = "suite/props.rs"]
mod props;
#[path = "suite/reference.rs"]
mod reference;
#[path = "suite/traces.rs"]
mod traces;
