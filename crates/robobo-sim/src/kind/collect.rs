//! Foraging: collect the green food blocks.

use super::{Rules, StepFacts};
use crate::metrics::EpisodeMetrics;
use crate::task::Task;

/// Terminates when all food is collected; the metric is the food collected.
pub(crate) struct Collect;

impl Rules for Collect {
    fn primary_metric(&self) -> (&'static str, &'static str) {
        ("food_collected", "blocks")
    }

    fn step(&self, facts: &StepFacts, _success: &mut bool) -> bool {
        facts.all_food_collected
    }

    fn primary(&self, metrics: &EpisodeMetrics, _success: bool) -> f64 {
        f64::from(metrics.food_collected)
    }

    fn requires(&self, task: &Task) -> Result<(), (&'static str, &'static str)> {
        if task.food.as_ref().is_none_or(|f| f.count == 0) {
            return Err(("food", "a Collect task needs `food` with count >= 1"));
        }
        Ok(())
    }
}
