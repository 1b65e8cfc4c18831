//! A task file: its shape (plain serde structs, every field named, unknown fields rejected) and its
//! compilation into a validated [`Task`](super::Task).

use super::*;
use serde::Deserialize;

/// The file's shape.
pub(super) mod raw {
    use super::*;

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    pub struct Task {
        pub name: String,
        pub kind: TaskKind,
        pub arena: Arena,
        #[serde(default)]
        pub physics: Option<Physics>,
        pub time_limit: u32,
        pub layout: Layout,
        pub start_heading: StartHeading,
        #[serde(default)]
        pub walls: Vec<Wall>,
        #[serde(default)]
        pub obstacles: Option<Obstacles>,
        #[serde(default)]
        pub food: Option<Food>,
        #[serde(default)]
        pub block: Option<Block>,
        #[serde(default)]
        pub target: Option<Target>,
        pub pusher: bool,
        pub ir: Ir,
        pub camera: Camera,
        pub actions: Vec<ActionSpec>,
        pub observation: Vec<ObservationPart>,
        #[serde(default)]
        pub randomize: Option<crate::Randomization>,
    }

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    pub struct Arena {
        pub size: f64,
        pub wall_height: f64,
    }

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    pub struct Physics {
        pub dt: f64,
        pub action_duration: f64,
    }

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    pub struct Wall {
        pub from: (f64, f64),
        pub to: (f64, f64),
    }

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    pub struct Obstacles {
        pub count: u32,
        pub min_size: f64,
        pub max_size: f64,
        pub height: f64,
        pub clear_radius: f64,
    }

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    pub struct Food {
        pub count: u32,
        pub size: f64,
        pub height: f64,
        #[serde(default)]
        pub positions: Option<Vec<(f64, f64)>>,
    }

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    pub struct Block {
        pub size: f64,
        pub height: f64,
        pub mass: f64,
        pub friction: f64,
        pub floor_damping: f64,
        pub distance: (f64, f64),
        pub bearing_deg: f64,
    }

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    pub struct Target {
        pub size: f64,
        pub distance_from_block: (f64, f64),
        pub bearing_deg: f64,
    }

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    pub struct Ir {
        pub range: f64,
        pub rays: u32,
        pub fan_deg: f64,
        pub noise: IrNoise,
    }

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    pub struct Camera {
        pub width: u32,
        pub height: u32,
        pub hfov_deg: f64,
        pub pan_deg: f64,
        pub tilt_deg: f64,
        pub mount_height: f64,
    }
}

/// The raw file's values in the validated shape, then [`check`]ed with errors located in `source`.
pub(super) fn compile(raw: raw::Task, source: &str, origin: &str) -> Result<Task, SimError> {
    let physics = raw.physics.map_or_else(PhysicsSpec::default, |p| PhysicsSpec {
        dt: p.dt,
        action_duration: p.action_duration,
        // A saturating cast (NaN gives 0); `check` refuses a count that is not the whole ratio.
        substeps: (p.action_duration / p.dt).round() as u32,
    });
    let task = Task {
        name: raw.name,
        origin: origin.to_owned(),
        kind: raw.kind,
        arena_size: raw.arena.size,
        wall_height: raw.arena.wall_height,
        physics,
        time_limit: raw.time_limit,
        layout: raw.layout,
        start_heading: raw.start_heading,
        walls: raw
            .walls
            .iter()
            .map(|w| WallSpec {
                from: w.from,
                to: w.to,
            })
            .collect(),
        obstacles: raw.obstacles.map(|o| ObstacleSpec {
            count: o.count,
            min_size: o.min_size,
            max_size: o.max_size,
            height: o.height,
            clear_radius: o.clear_radius,
        }),
        food: raw.food.map(|f| FoodSpec {
            count: f.count,
            size: f.size,
            height: f.height,
            positions: f.positions,
        }),
        block: raw.block.map(|b| BlockSpec {
            size: b.size,
            height: b.height,
            mass: b.mass,
            friction: b.friction,
            floor_damping: b.floor_damping,
            distance: b.distance,
            bearing_deg: b.bearing_deg,
        }),
        target: raw.target.map(|t| TargetSpec {
            size: t.size,
            distance_from_block: t.distance_from_block,
            bearing_deg: t.bearing_deg,
        }),
        pusher: raw.pusher,
        ir: IrSpec {
            range: raw.ir.range,
            rays: raw.ir.rays,
            fan_deg: raw.ir.fan_deg,
            noise: raw.ir.noise,
            grid: None,
        },
        camera: CameraSpec {
            width: raw.camera.width,
            height: raw.camera.height,
            hfov_deg: raw.camera.hfov_deg,
            pan_deg: raw.camera.pan_deg,
            tilt_deg: raw.camera.tilt_deg,
            mount_height: raw.camera.mount_height,
        },
        actions: raw.actions,
        observation: raw.observation,
        randomize: raw.randomize,
    };
    check(&task, &|field, message| {
        SimError::invalid(origin, source, field, message)
    })?;
    Ok(task)
}
