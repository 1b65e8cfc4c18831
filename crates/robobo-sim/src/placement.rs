//! The placement grid: the arena divided into square cells, where obstacles and food are placed (one per
//! cell, outside the start's clear circle). Used by the world to draw a layout and by the task's
//! validation to check that what a task asks for fits.

use crate::geometry::Vec2;
use crate::wall::WallSpec;

/// Side of a placement cell for obstacles and food (m).
pub(crate) const CELL: f64 = 0.25;

/// The number of placement cells outside the start's clear circle and off the walls.
pub(crate) fn free_cell_count(arena_size: f64, clear_radius: f64, walls: &[WallSpec]) -> usize {
    let side = arena_size / cells_per_side(arena_size) as f64;
    cell_centres(arena_size)
        .into_iter()
        .filter(|c| f64::from(c.length()) > clear_radius + 0.5 * CELL)
        .filter(|c| !on_a_wall(*c, side, walls))
        .count()
}

/// Whether the placement cell centred at `c` (of side `side`) overlaps a wall or comes within
/// [`WALL_MARGIN`] of one: what is placed in a cell stays inside it, so it never touches a wall.
pub(crate) fn on_a_wall(c: Vec2, side: f64, walls: &[WallSpec]) -> bool {
    let h = 0.5 * side + WALL_MARGIN;
    let (x, y) = (f64::from(c.x), f64::from(c.y));
    walls
        .iter()
        .any(|w| x + h > w.from.0 && x - h < w.to.0 && y + h > w.from.1 && y - h < w.to.1)
}

/// The gap kept between a wall and the placement cells used beside it (m), so that a seeded obstacle
/// never closes a wall's gap by touching it.
pub(crate) const WALL_MARGIN: f64 = 0.05;

pub(crate) fn cells_per_side(arena_size: f64) -> usize {
    ((arena_size / CELL).floor() as usize).max(1)
}

pub(crate) fn cell_centres(arena_size: f64) -> Vec<Vec2> {
    let n = cells_per_side(arena_size);
    let side = arena_size / n as f64;
    let mut centres = Vec::with_capacity(n * n);
    for j in 0..n {
        for i in 0..n {
            let x = -arena_size / 2.0 + (i as f64 + 0.5) * side;
            let y = -arena_size / 2.0 + (j as f64 + 0.5) * side;
            centres.push(Vec2::new(x as f32, y as f32));
        }
    }
    centres
}
