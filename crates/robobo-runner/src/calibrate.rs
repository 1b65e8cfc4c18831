//! `robobo-lab calibrate`: a task's scale before any training. Over the same episode seeds it plays a
//! uniformly random policy and a hand-written controller through the one episode loop
//! (`agent::play_episode`), and computes a ceiling no policy can exceed, for the task's primary metric
//! and its secondary one. A task has headroom when the controller is well above random and well below
//! the ceiling; `scenarios/tasks/explore.ron`'s parameters were chosen this way (REPRODUCTION.md).

use std::collections::VecDeque;

use agent::{Controller, UniformRandom, play_episode};
use robobo_sim::{COVERAGE_CELL, Coverage, Env, ObservationPart, Task, robobo};

use crate::error::{Error, Result};
use crate::render::Unshaped;
use robobo_report as report;

/// One policy's figures over the seeds.
#[derive(Debug, Clone, PartialEq)]
pub struct PolicyFigures {
    /// The policy's name: `random` or `controller`.
    pub policy: &'static str,
    /// The primary metric of each episode, in seed order.
    pub primary: Vec<f64>,
    /// The secondary metric of each episode (the distance without collision when the kind has none).
    pub secondary: Vec<f64>,
    /// Collisions (agent steps in contact) of each episode.
    pub collisions: Vec<u32>,
}

/// The ceiling of the coverage metric: the smaller of what the time limit allows and what the walls
/// leave free.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ceiling {
    /// The longest path the action set can drive in the time limit (m): the fastest action's forward
    /// speed times the episode's duration. Also the ceiling of the distance without collision.
    pub distance: f64,
    /// The most coverage cells a path of that length enters when it crosses the grid diagonally (the
    /// most grid lines per metre of any straight path, `sqrt 2 / cell`), plus the start cell.
    pub cells_by_time: u32,
    /// The coverage cells the axle midpoint can reach at all: cells with a point at least half the
    /// body's width from every wall (sampled every centimetre), connected to the start cell.
    pub cells_free: u32,
}

impl Ceiling {
    /// The coverage ceiling: the smaller bound.
    pub fn cells(&self) -> u32 {
        self.cells_by_time.min(self.cells_free)
    }
}

/// What `calibrate` found.
#[derive(Debug, Clone, PartialEq)]
pub struct Calibration {
    /// The task's name.
    pub task: String,
    /// The seeds played (0..seeds).
    pub seeds: u64,
    /// The primary metric's name and unit.
    pub primary_metric: (&'static str, &'static str),
    /// The random policy's and the controller's figures.
    pub policies: Vec<PolicyFigures>,
    /// The ceiling.
    pub ceiling: Ceiling,
}

/// Plays `seeds` episodes (seeds `0..seeds`) of `task` with the random policy and the hand-written
/// controller, and computes the ceiling.
pub fn calibrate(task: &Task, seeds: u64) -> Result<Calibration> {
    let sim_error = |cause| Error::Sim {
        context: task.origin.clone(),
        cause,
    };
    let mut env = Unshaped(Env::new(task).map_err(sim_error)?);
    let mut policies = Vec::new();
    for policy in ["random", "controller"] {
        let mut figures = PolicyFigures {
            policy,
            primary: Vec::new(),
            secondary: Vec::new(),
            collisions: Vec::new(),
        };
        for seed in 0..seeds {
            let mut controller: Box<dyn Controller> = match policy {
                "random" => Box::new(UniformRandom::new(env.0.num_actions(), seed)),
                _ => Box::new(Bounce::new(task, seed)?),
            };
            play_episode(&mut env, seed, controller.as_mut(), |_| {
                std::ops::ControlFlow::Continue(())
            })
            .map_err(|cause| Error::Agent {
                context: format!("calibrate {} {policy} seed {seed}", task.name),
                cause,
            })?;
            let m = env.0.episode_metrics();
            figures.primary.push(m.primary);
            figures
                .secondary
                .push(m.secondary.unwrap_or(m.distance_without_collision));
            figures.collisions.push(m.collisions);
        }
        policies.push(figures);
    }
    Ok(Calibration {
        task: task.name.clone(),
        seeds,
        primary_metric: task.kind.primary_metric(),
        policies,
        ceiling: ceiling(task),
    })
}

/// The ceiling of `task`'s coverage and distance (see [`Ceiling`]).
pub fn ceiling(task: &Task) -> Ceiling {
    let fastest = (task.actions.iter())
        .map(|a| ((a.left + a.right) / 2.0).abs() / 100.0 * robobo::MAX_SPEED)
        .fold(0.0, f64::max);
    let distance = fastest * task.physics.action_duration * f64::from(task.time_limit);
    let cells_by_time = 1 + (std::f64::consts::SQRT_2 * distance / COVERAGE_CELL).ceil() as u32;

    // Free cells: a flood fill over the coverage grid (8 neighbours) from the start cell, through cells
    // where the axle midpoint can stand (a point half the body's width clear of every wall).
    let grid = Coverage::new(task.arena_size);
    let n = grid.per_side();
    let half = task.arena_size / 2.0;
    let clear = robobo::BODY_WIDTH / 2.0;
    let free = |column: usize, row: usize| {
        (0..=10).any(|i| {
            (0..=10).any(|j| {
                let x = -half + (column as f64 + f64::from(i) / 10.0) * COVERAGE_CELL;
                let y = -half + (row as f64 + f64::from(j) / 10.0) * COVERAGE_CELL;
                x.abs() <= half - clear
                    && y.abs() <= half - clear
                    && task.walls.iter().all(|w| w.distance_to(x, y) >= clear)
            })
        })
    };
    let mut seen = vec![false; n * n];
    let start = grid.cell_of(0.0, 0.0);
    let mut queue = VecDeque::from([start]);
    seen[start.1 * n + start.0] = true;
    let mut cells_free = 0;
    while let Some((c, r)) = queue.pop_front() {
        cells_free += 1;
        for (dc, dr) in [
            (-1, -1),
            (-1, 0),
            (-1, 1),
            (0, -1),
            (0, 1),
            (1, -1),
            (1, 0),
            (1, 1),
        ] {
            let (Some(c2), Some(r2)) = (c.checked_add_signed(dc), r.checked_add_signed(dr)) else {
                continue;
            };
            if c2 < n && r2 < n && !seen[r2 * n + c2] && free(c2, r2) {
                seen[r2 * n + c2] = true;
                queue.push_back((c2, r2));
            }
        }
    }
    Ceiling {
        distance,
        cells_by_time,
        cells_free,
    }
}

/// The hand-written controller: drive straight ahead (alternating the two forward arcs); when the front
/// IR sensors see something within about 10 cm, or a side sensor within about 7 cm, turn on the spot away
/// from the nearer side for a random 2 to 6 steps (55 to 165 degrees), then drive on. A "bounce" random
/// walk, as a vacuum robot without a map explores. It reads only the observation (the IR readings,
/// un-normalised), as the agent does; its turn lengths come from the episode seed.
pub struct Bounce {
    rng: rand_chacha::ChaCha8Rng,
    /// Where the 8 IR readings start in the observation, and their normalisation.
    ir_at: usize,
    ir: robobo_sim::Normalise,
    actions: BounceActions,
    turning: Option<(usize, u32)>,
    step: u64,
}

#[derive(Debug, Clone, Copy)]
struct BounceActions {
    forward_left: usize,
    forward_right: usize,
    left: usize,
    right: usize,
}

impl Bounce {
    /// The controller for `task` (which must observe the IR readings and have avoid's action names),
    /// its turns drawn from `seed`.
    pub fn new(task: &Task, seed: u64) -> Result<Bounce> {
        use rand::SeedableRng;
        let mut at = 0;
        let mut ir = None;
        for part in &task.observation {
            if let ObservationPart::Ir(n) = part {
                ir = Some(*n);
                break;
            }
            at += part.value_count();
        }
        let ir = ir.ok_or_else(|| {
            Error::Invalid(format!(
                "{}: the hand-written controller reads the IR sensors, and the observation has no Ir part",
                task.origin
            ))
        })?;
        let action = |name: &str| {
            task.actions.iter().position(|a| a.name == name).ok_or_else(|| {
                Error::Invalid(format!(
                    "{}: the hand-written controller needs an action named {name:?} (actions: {})",
                    task.origin,
                    task.action_names().join(", ")
                ))
            })
        };
        Ok(Bounce {
            rng: rand_chacha::ChaCha8Rng::seed_from_u64(seed),
            ir_at: at,
            ir,
            actions: BounceActions {
                forward_left: action("forward_left")?,
                forward_right: action("forward_right")?,
                left: action("left")?,
                right: action("right")?,
            },
            turning: None,
            step: 0,
        })
    }

    /// The raw IR reading of sensor `i` (Robobo's order) from the observation.
    fn reading(&self, observation: &[f32], i: usize) -> f64 {
        let o = f64::from(observation.get(self.ir_at + i).copied().unwrap_or(0.0));
        match self.ir {
            robobo_sim::Normalise::Linear(s) => o / s,
            robobo_sim::Normalise::Log1p(s) => (o / s).exp() - 1.0,
        }
    }
}

impl Controller for Bounce {
    fn act(&mut self, observation: &[f32]) -> std::result::Result<usize, agent::Error> {
        use rand::Rng;
        self.step += 1;
        if let Some((action, left)) = self.turning {
            self.turning = (left > 1).then_some((action, left - 1));
            return Ok(action);
        }
        // Robobo's order: BackL, BackR, FrontL, FrontR, FrontC, FrontRR, BackC, FrontLL.
        let ir = |i| self.reading(observation, i);
        let (front_l, front_r, front_c, front_rr, front_ll) = (ir(2), ir(3), ir(4), ir(5), ir(7));
        if front_c.max(front_l).max(front_r) > 20.0 || front_ll > 40.0 || front_rr > 40.0 {
            let action = if front_l + front_ll > front_r + front_rr {
                self.actions.right
            } else {
                self.actions.left
            };
            let steps = self.rng.random_range(2..=6u32);
            self.turning = (steps > 1).then_some((action, steps - 1));
            return Ok(action);
        }
        Ok(if self.step.is_multiple_of(2) {
            self.actions.forward_left
        } else {
            self.actions.forward_right
        })
    }
}

impl Calibration {
    /// The calibration as a Markdown table: per policy the mean, median and range of both metrics and
    /// the collisions, then the ceiling.
    pub fn markdown(&self) -> String {
        use std::fmt::Write as _;
        let (name, unit) = self.primary_metric;
        let mut out = format!(
            "{}: {} seeds (0..{})\n\n| policy | {name} ({unit}): mean | median | min..max | distance without \
             collision (m): mean | min..max | collisions / episode |\n| --- | ---: | ---: | ---: | ---: | ---: | ---: |\n",
            self.task, self.seeds, self.seeds
        );
        for p in &self.policies {
            let (pm, pmed, plo, phi) = describe(&p.primary);
            let (sm, _, slo, shi) = describe(&p.secondary);
            let collisions =
                p.collisions.iter().map(|&c| f64::from(c)).sum::<f64>() / p.collisions.len().max(1) as f64;
            let _ = writeln!(
                out,
                "| {} | {pm:.1} | {pmed:.1} | {plo:.0}..{phi:.0} | {sm:.2} | {slo:.2}..{shi:.2} | {collisions:.1} |",
                p.policy
            );
        }
        let c = &self.ceiling;
        let primary = if name == "cells_visited" {
            format!(
                "{} (min of {} by time, {} free)",
                c.cells(),
                c.cells_by_time,
                c.cells_free
            )
        } else {
            format!("{:.2}", c.distance)
        };
        let _ = writeln!(out, "| ceiling | {primary} | | | {:.2} | | 0 |", c.distance);
        out
    }
}

/// Mean, median (the report's statistics), min and max (NaN for none).
fn describe(values: &[f64]) -> (f64, f64, f64, f64) {
    let nan = f64::NAN;
    (
        report::mean(values).unwrap_or(nan),
        report::median(values).unwrap_or(nan),
        values.iter().copied().reduce(f64::min).unwrap_or(nan),
        values.iter().copied().reduce(f64::max).unwrap_or(nan),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn task(name: &str) -> Task {
        Task::from_path(format!(
            "{}/../../scenarios/tasks/{name}.ron",
            env!("CARGO_MANIFEST_DIR")
        ))
        .unwrap()
    }

    #[test]
    fn the_ceiling_of_explore_follows_from_the_action_set_and_the_walls() {
        let t = task("explore");
        let c = ceiling(&t);
        // The fastest action's wheels average 52.5 of 100: 0.21 m/s, 0.063 m per 0.3 s step.
        assert!(
            (c.distance - 0.063 * f64::from(t.time_limit)).abs() < 1e-9,
            "{c:?}"
        );
        let by_time = 1 + (std::f64::consts::SQRT_2 * c.distance / 0.1).ceil() as u32;
        assert_eq!(c.cells_by_time, by_time);
        // Fewer free cells than the 900 of a 3 m arena (the walls), but most of them (all rooms connect).
        assert!(c.cells_free > 700 && c.cells_free < 900, "{c:?}");
        // An open arena: every cell of 2 m's 20 x 20 is free.
        assert_eq!(ceiling(&task("avoid")).cells_free, 400);
    }

    #[test]
    fn the_controller_covers_more_than_random_and_both_stay_under_the_ceiling() {
        let t = task("explore");
        let cal = calibrate(&t, 3).unwrap();
        let mean = |p: &PolicyFigures| p.primary.iter().sum::<f64>() / p.primary.len() as f64;
        let (random, controller) = (mean(&cal.policies[0]), mean(&cal.policies[1]));
        assert!(
            controller > 1.5 * random,
            "controller {controller}, random {random}"
        );
        let top = f64::from(cal.ceiling.cells());
        for p in &cal.policies {
            assert!(p.primary.iter().all(|&x| x >= 1.0 && x <= top), "{p:?}");
            assert!(
                p.secondary.iter().all(|&d| d <= cal.ceiling.distance + 1e-9),
                "{p:?}"
            );
        }
        assert!(cal.markdown().contains("| controller |"));
    }
}
