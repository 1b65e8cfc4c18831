//! agent: crate under construction.
