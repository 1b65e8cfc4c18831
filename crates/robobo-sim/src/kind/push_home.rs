//! Take it home: push the red block into the green target area.

use super::{Rules, StepFacts};
use crate::metrics::EpisodeMetrics;
use crate::task::Task;

/// Terminates when the block is delivered; the metric is delivered (0 or 1).
pub(crate) struct PushHome;

impl Rules for PushHome {
    fn primary_metric(&self) -> (&'static str, &'static str) {
        ("delivered", "0/1")
    }

    fn step(&self, facts: &StepFacts, _success: &mut bool) -> bool {
        facts.delivered
    }

    fn primary(&self, metrics: &EpisodeMetrics, _success: bool) -> f64 {
        f64::from(u8::from(metrics.delivered))
    }

    fn requires(&self, task: &Task) -> Result<(), (&'static str, &'static str)> {
        if task.target.is_none() {
            return Err(("target", "a PushHome task needs a `block` and a `target`"));
        }
        Ok(())
    }
}
