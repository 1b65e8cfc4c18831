//! The rules of a valid task, shared by loading a file and by [`Task::validate`](super::Task::validate).

use super::*;
use crate::placement;

/// The largest `time_limit` a task may set (agent steps per episode): an episode's work is bounded by it.
pub const MAX_TIME_LIMIT: u32 = 1_000_000;
/// The most food blocks a task may place (seeded or at explicit positions).
pub const MAX_FOOD: u32 = 1_000;
/// The largest normalisation scale of an observation part: scaled readings stay finite in `f32` (a
/// reading times 1e6 is far below `f32::MAX` for every signal the simulator measures).
pub const MAX_NORMALISATION_SCALE: f64 = 1e6;
/// The most actions a task may declare.
pub const MAX_ACTIONS: usize = 256;
/// The most parts an observation may list.
pub const MAX_OBSERVATION_PARTS: usize = 64;
/// The most interior walls a task may declare.
pub const MAX_WALLS: usize = 256;
/// The thinnest an interior wall may be on either axis (m).
pub const MIN_WALL_THICKNESS: f64 = 0.02;
/// How far every interior wall stays from the start, the arena's centre (m): the robot's body reaches
/// 0.157 m from its axle midpoint (the back corners), so it starts clear of every wall in any heading.
pub const WALL_START_CLEARANCE: f64 = 0.2;

/// Every range and consistency rule of a task; `bad(field, message)` makes the error, located in a file or
/// not. Shared by loading ([`Task::from_ron_str`]) and [`Task::validate`], so a task built in code obeys
/// the same rules as one read from a file. Every size and count has an upper bound, and sums are
/// computed without overflow, so the work a valid task asks for (placements, rays, pixels, steps) is
/// bounded.
pub(super) fn check(task: &Task, bad: &dyn Fn(&str, String) -> SimError) -> Result<(), SimError> {
    let positive = |field: &str, value: f64| {
        if value.is_finite() && value > 0.0 {
            Ok(value)
        } else {
            Err(bad(field, format!("must be a positive number (got {value})")))
        }
    };
    let in_range = |field: &str, value: f64, lo: f64, hi: f64| {
        if value.is_finite() && (lo..=hi).contains(&value) {
            Ok(value)
        } else {
            Err(bad(field, format!("must be in {lo}..={hi} (got {value})")))
        }
    };

    if task.name.trim().is_empty() {
        return Err(bad("name", "must not be empty".into()));
    }
    let arena_size = in_range("arena.size", task.arena_size, 0.8, 20.0)?;
    positive("arena.wall_height", task.wall_height)?;
    let p = task.physics;
    let dt = in_range("physics.dt", p.dt, 0.001, 0.1)?;
    let duration = in_range("physics.action_duration", p.action_duration, dt, 5.0)?;
    let substeps = (duration / dt).round();
    if ((substeps * dt) - duration).abs() > 1e-9 * duration.max(1.0) || f64::from(p.substeps) != substeps {
        return Err(bad(
            "physics.action_duration",
            format!("must be a whole number of physics steps of {dt} s (got {duration})"),
        ));
    }
    if !(1..=MAX_TIME_LIMIT).contains(&task.time_limit) {
        return Err(bad(
            "time_limit",
            format!("must be in 1..={MAX_TIME_LIMIT} (got {})", task.time_limit),
        ));
    }
    if let StartHeading::Degrees(d) = task.start_heading
        && !d.is_finite()
    {
        return Err(bad("start_heading", format!("must be finite (got {d})")));
    }

    if task.walls.len() > MAX_WALLS {
        return Err(bad(
            "walls",
            format!("must list at most {MAX_WALLS} walls (got {})", task.walls.len()),
        ));
    }
    let half = arena_size / 2.0;
    for (i, w) in task.walls.iter().enumerate() {
        for (corner, (x, y)) in [("from", w.from), ("to", w.to)] {
            let field = format!("walls[{i}].{corner}");
            for v in [x, y] {
                if !(v.is_finite() && (-half..=half).contains(&v)) {
                    return Err(bad(
                        &field,
                        format!("({x}, {y}) must lie inside the arena, -{half}..={half} m on both axes"),
                    ));
                }
            }
        }
        let (width, depth) = (w.to.0 - w.from.0, w.to.1 - w.from.1);
        if width < MIN_WALL_THICKNESS || depth < MIN_WALL_THICKNESS {
            return Err(bad(
                &format!("walls[{i}].to"),
                format!(
                    "must exceed `from` by at least {MIN_WALL_THICKNESS} m on both axes (the wall is \
                     {width:.3} x {depth:.3} m from ({}, {}) to ({}, {}))",
                    w.from.0, w.from.1, w.to.0, w.to.1
                ),
            ));
        }
        let clearance = w.distance_to(0.0, 0.0);
        if clearance < WALL_START_CLEARANCE {
            return Err(bad(
                &format!("walls[{i}].from"),
                format!(
                    "the wall comes {clearance:.3} m from the start (the arena's centre): it must stay at \
                     least {WALL_START_CLEARANCE} m away, so the robot starts clear in any heading"
                ),
            ));
        }
    }
    if let Some(o) = task.obstacles {
        let min_size = positive("obstacles.min_size", o.min_size)?;
        in_range("obstacles.max_size", o.max_size, min_size, placement::CELL * 0.7)?;
        positive("obstacles.height", o.height)?;
        in_range("obstacles.clear_radius", o.clear_radius, 0.2, arena_size / 2.0)?;
    }
    if let Some(f) = &task.food {
        if f.count > MAX_FOOD {
            return Err(bad(
                "food.count",
                format!("must be at most {MAX_FOOD} (got {})", f.count),
            ));
        }
        if let Some(ps) = &f.positions {
            if ps.len() != f.count as usize {
                return Err(bad(
                    "food.positions",
                    format!("lists {} positions for a count of {}", ps.len(), f.count),
                ));
            }
            let edge = arena_size / 2.0 - f.size;
            for &(x, y) in ps {
                in_range("food.positions", x, -edge, edge)?;
                in_range("food.positions", y, -edge, edge)?;
            }
        }
        in_range("food.size", f.size, 0.01, placement::CELL * 0.7)?;
        positive("food.height", f.height)?;
    }
    if let Some(b) = task.block {
        let (lo, hi) = b.distance;
        in_range("block.distance", lo, 0.2, arena_size / 2.0)?;
        in_range("block.distance", hi, lo, arena_size / 2.0)?;
        in_range("block.size", b.size, 0.02, 0.3)?;
        positive("block.height", b.height)?;
        positive("block.mass", b.mass)?;
        in_range("block.friction", b.friction, 0.0, 2.0)?;
        in_range("block.floor_damping", b.floor_damping, 0.0, 100.0)?;
        in_range("block.bearing_deg", b.bearing_deg, 0.0, 180.0)?;
    }
    if let Some(t) = task.target {
        if task.block.is_none() {
            return Err(bad("target", "a target area needs a `block` to deliver".into()));
        }
        let (lo, hi) = t.distance_from_block;
        in_range("target.distance_from_block", lo, 0.0, arena_size)?;
        in_range("target.distance_from_block", hi, lo, arena_size)?;
        in_range("target.size", t.size, 0.05, arena_size / 2.0)?;
        in_range("target.bearing_deg", t.bearing_deg, 0.0, 180.0)?;
    }
    if let Err((field, message)) = task.kind.rules().requires(task) {
        return Err(bad(field, message.into()));
    }
    // Obstacles and food share the placement grid's free cells. The sum is taken in u64: two u32
    // counts near u32::MAX must not wrap into a small number that passes.
    let cells = placement::free_cell_count(
        arena_size,
        task.obstacles.map_or(0.35, |o| o.clear_radius),
        &task.walls,
    );
    let seeded_food = task
        .food
        .as_ref()
        .filter(|f| f.positions.is_none())
        .map_or(0, |f| f.count);
    let wanted = u64::from(task.obstacles.map_or(0, |o| o.count)) + u64::from(seeded_food);
    let free = cells.saturating_sub(6) as u64;
    if wanted > free {
        let field = if seeded_food > 0 {
            "food.count"
        } else {
            "obstacles.count"
        };
        return Err(bad(
            field,
            format!(
                "{wanted} obstacles and food do not fit: the arena has {free} free placement cells \
                 ({} m each, a few kept free for the block and target)",
                placement::CELL
            ),
        ));
    }

    in_range("ir.range", task.ir.range, 0.02, 1.0)?;
    // Up to 16: the course simulator's count per sensor (robobo-py's SimulationRobobo uses it).
    in_range("ir.rays", f64::from(task.ir.rays), 1.0, 16.0)?;
    in_range("ir.fan_deg", task.ir.fan_deg, 0.0, 90.0)?;
    if let Some(randomize) = &task.randomize {
        randomize.check(&|field, message| bad(&format!("randomize.{field}"), message))?;
    }
    if let IrNoise::Multiplicative { std } = task.ir.noise {
        in_range("ir.noise.std", std, 0.0, 1.0)?;
    }
    let camera = &task.camera;
    in_range("camera.width", f64::from(camera.width), 3.0, 512.0)?;
    in_range("camera.height", f64::from(camera.height), 3.0, 512.0)?;
    in_range("camera.hfov_deg", camera.hfov_deg, 10.0, 150.0)?;
    in_range("camera.pan_deg", camera.pan_deg, -180.0, 180.0)?;
    in_range("camera.tilt_deg", camera.tilt_deg, -80.0, 45.0)?;
    in_range("camera.mount_height", camera.mount_height, 0.02, 1.0)?;
    if task.actions.is_empty() || task.actions.len() > MAX_ACTIONS {
        return Err(bad(
            "actions",
            format!("must list 1..={MAX_ACTIONS} actions (got {})", task.actions.len()),
        ));
    }
    for (i, action) in task.actions.iter().enumerate() {
        let field = format!("actions[{i}]");
        in_range(&format!("{field}.left"), action.left, -100.0, 100.0)?;
        in_range(&format!("{field}.right"), action.right, -100.0, 100.0)?;
        if action.name.trim().is_empty() {
            return Err(bad(&format!("{field}.name"), "must not be empty".into()));
        }
        if task.actions[..i].iter().any(|a| a.name == action.name) {
            return Err(bad(
                &format!("{field}.name"),
                format!("duplicate action name {:?}", action.name),
            ));
        }
    }
    if task.observation.is_empty() || task.observation.len() > MAX_OBSERVATION_PARTS {
        return Err(bad(
            "observation",
            format!(
                "must list 1..={MAX_OBSERVATION_PARTS} parts (got {})",
                task.observation.len()
            ),
        ));
    }
    for (i, part) in task.observation.iter().enumerate() {
        let norm = match part {
            ObservationPart::Ir(n)
            | ObservationPart::Wheels(n)
            | ObservationPart::GreenThirds(n)
            | ObservationPart::RedThirds(n) => Some(*n),
            ObservationPart::RedBottom => None,
            ObservationPart::Pixels { frames } => {
                if !(1..=8).contains(frames) {
                    return Err(bad(
                        "observation",
                        format!("part {i}: Pixels frames must be in 1..=8 (got {frames})"),
                    ));
                }
                if task.observation.len() != 1 {
                    return Err(bad(
                        "observation",
                        "Pixels must be the observation's only part".into(),
                    ));
                }
                None
            }
        };
        if let Some(n) = norm
            && !(n.scale().is_finite() && n.scale() > 0.0 && n.scale() <= MAX_NORMALISATION_SCALE)
        {
            return Err(bad(
                "observation",
                format!(
                    "part {i}: the normalisation scale must be positive and at most {MAX_NORMALISATION_SCALE} \
                     (got {:?})",
                    n.scale()
                ),
            ));
        }
    }
    Ok(())
}
