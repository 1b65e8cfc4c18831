//! robobo-sim: crate under construction.
