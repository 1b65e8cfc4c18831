//! Seed 001's touch tasks: touch the red block, with any part or with the front only.

use super::{Rules, StepFacts};
use crate::metrics::EpisodeMetrics;
use crate::task::Task;
use crate::world::BlockContact;

/// Terminates on the first contact with the block or on touching a wall or obstacle; a success when the
/// contact was with an allowed part (any, or the front only). The metric is success (0 or 1).
pub(crate) struct Touch {
    /// Only a contact with the front (the pusher, or the body's front face) succeeds.
    pub front_only: bool,
}

impl Rules for Touch {
    fn primary_metric(&self) -> (&'static str, &'static str) {
        ("success", "0/1")
    }

    fn step(&self, facts: &StepFacts, success: &mut bool) -> bool {
        *success = match facts.contact {
            Some(BlockContact::Front) => true,
            Some(BlockContact::Other) => !self.front_only,
            None => false,
        };
        facts.contact.is_some() || facts.collided
    }

    fn primary(&self, _metrics: &EpisodeMetrics, success: bool) -> f64 {
        f64::from(u8::from(success))
    }

    fn requires(&self, task: &Task) -> Result<(), (&'static str, &'static str)> {
        if task.block.is_none() {
            return Err(("block", "a touch task needs a `block` to touch"));
        }
        Ok(())
    }
}
