//! Exploration: cover as much of a walled arena as possible without touching anything.
//!
//! The avoid task saturates (a robot circling widely drives as far without collision as one that
//! explores), so this kind's primary metric is the area covered: the distinct cells of the 10 cm grid
//! ([`crate::Coverage`]) the robot's axle midpoint visited while it touched nothing, which circling
//! cannot raise past the circle's cells. The distance without collision is its secondary metric.

use super::{Rules, StepFacts};
use crate::metrics::EpisodeMetrics;

/// Never terminates (only the time limit truncates); the metric is the cells visited without contact.
pub(crate) struct Explore;

impl Rules for Explore {
    fn primary_metric(&self) -> (&'static str, &'static str) {
        ("cells_visited", "cells")
    }

    fn step(&self, _facts: &StepFacts, _success: &mut bool) -> bool {
        false
    }

    fn primary(&self, metrics: &EpisodeMetrics, _success: bool) -> f64 {
        f64::from(metrics.cells_visited)
    }

    fn secondary_metric(&self) -> Option<(&'static str, &'static str)> {
        Some(("distance_without_collision", "m"))
    }

    fn secondary(&self, metrics: &EpisodeMetrics) -> Option<f64> {
        Some(metrics.distance_without_collision)
    }
}
