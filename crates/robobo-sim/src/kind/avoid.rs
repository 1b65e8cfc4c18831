//! Obstacle avoidance: drive far without touching a wall or obstacle.

use super::{Rules, StepFacts};
use crate::metrics::EpisodeMetrics;

/// Never terminates (only the time limit truncates); the metric is the distance without collision.
pub(crate) struct Avoid;

impl Rules for Avoid {
    fn primary_metric(&self) -> (&'static str, &'static str) {
        ("distance_without_collision", "m")
    }

    fn step(&self, _facts: &StepFacts, _success: &mut bool) -> bool {
        false
    }

    fn primary(&self, metrics: &EpisodeMetrics, _success: bool) -> f64 {
        metrics.distance_without_collision
    }
}
