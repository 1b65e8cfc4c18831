//! The placement grid: the arena divided into square cells, where obstacles and food are placed (one per
//! cell, outside the start's clear circle). Used by the world to draw a layout and by the task's
//! validation to check that what a task asks for fits.

use crate::geometry::Vec2;

/// Side of a placement cell for obstacles and food (m).
pub(crate) const CELL: f64 = 0.25;

/// The number of placement cells outside the start's clear circle.
pub(crate) fn free_cell_count(arena_size: f64, clear_radius: f64) -> usize {
    cell_centres(arena_size)
        .into_iter()
        .filter(|c| f64::from(c.length()) > clear_radius + 0.5 * CELL)
        .count()
}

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
