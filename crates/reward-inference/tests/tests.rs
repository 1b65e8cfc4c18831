//! The reward-inference integration tests, in one binary.
