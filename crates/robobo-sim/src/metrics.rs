//! [`EpisodeMetrics`]: what an episode did, whatever the reward.

/// The task metrics of the current episode, independent of any reward.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EpisodeMetrics {
    /// Agent steps taken.
    pub steps: u32,
    /// Agent steps during which the robot touched a wall or obstacle.
    pub collisions: u32,
    /// Path length of the axle midpoint (m).
    pub distance_travelled: f64,
    /// Path length over agent steps without contact (m).
    pub distance_without_collision: f64,
    /// Food blocks collected.
    pub food_collected: u32,
    /// Whether the block lies in the target area now.
    pub delivered: bool,
    /// The first step at which the block lay in the target area.
    pub steps_to_deliver: Option<u32>,
    /// Distinct cells of the 10 cm coverage grid ([`crate::COVERAGE_CELL`]) the axle midpoint has been
    /// in while the robot touched nothing: at the reset, and after every physics step without contact.
    pub cells_visited: u32,
    /// The task kind's primary metric: avoid = `distance_without_collision` (m), explore =
    /// `cells_visited`, collect = `food_collected`, push_home = `delivered` (0/1), touch_any and
    /// touch_front = `success` (0/1). Name and unit: [`crate::TaskKind::primary_metric`].
    pub primary: f64,
    /// The task kind's secondary metric, if it has one (explore: `distance_without_collision`, m). Name
    /// and unit: [`crate::TaskKind::secondary_metric`].
    pub secondary: Option<f64>,
}

/// The metrics of an episode before its first step.
pub(crate) fn zero_metrics() -> EpisodeMetrics {
    EpisodeMetrics {
        steps: 0,
        collisions: 0,
        distance_travelled: 0.0,
        distance_without_collision: 0.0,
        food_collected: 0,
        delivered: false,
        steps_to_deliver: None,
        cells_visited: 0,
        primary: 0.0,
        secondary: None,
    }
}
