//! [`WallSpec`]: a static interior wall of a task, where the world builds it and placement avoids it.

/// A static interior wall: an axis-aligned box from corner `from` to corner `to`, as tall as the arena's
/// walls. Walls stand where the task file puts them in every episode (corridors, narrow gaps); seeded
/// obstacles and food are never placed on them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WallSpec {
    /// The corner with the smaller x and y (m, arena centre at 0).
    pub from: (f64, f64),
    /// The corner with the larger x and y (m).
    pub to: (f64, f64),
}

impl WallSpec {
    /// The wall's centre and half extents (m).
    pub fn centre_and_half(&self) -> ((f64, f64), (f64, f64)) {
        (
            ((self.from.0 + self.to.0) / 2.0, (self.from.1 + self.to.1) / 2.0),
            ((self.to.0 - self.from.0) / 2.0, (self.to.1 - self.from.1) / 2.0),
        )
    }

    /// The distance from point (`x`, `y`) to the wall (0 inside it).
    pub fn distance_to(&self, x: f64, y: f64) -> f64 {
        let dx = (self.from.0 - x).max(x - self.to.0).max(0.0);
        let dy = (self.from.1 - y).max(y - self.to.1).max(0.0);
        (dx * dx + dy * dy).sqrt()
    }
}
