//! The reward-inference integration tests, in one binary (faster links).

#[path = "suite/common.rs"]
mod common;
#[path = "suite/consistency.rs"]
mod consistency;
#[path = "suite/errors.rs"]
mod errors;
#[path = "suite/formats.rs"]
mod formats;
#[path = "suite/grounding.rs"]
mod grounding;
#[path = "suite/minimality.rs"]
mod minimality;
#[path = "suite/recovery.rs"]
mod recovery;
