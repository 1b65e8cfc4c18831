//! Tasks declared in RON: raw serde structs (the file's shape) compiled into a validated [`Task`].

use std::path::Path;

use serde::Deserialize;

use crate::error::{ErrorKind, SimError};

/// Which task a scenario is: decides the task's own end (`terminated`) and its primary metric.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
pub enum TaskKind {
    /// Move without touching walls or obstacles; never terminates, only truncates at the time limit.
    /// Primary metric: distance travelled without collision (m).
    Avoid,
    /// Collect the green food blocks; terminates when all are collected. Primary metric: food collected.
    Collect,
    /// Push the red block into the green target area; terminates when it is delivered.
    /// Primary metric: delivered (0 or 1).
    PushHome,
    /// Seed 001's first goal: touch the red block with any part of the robot. Terminates on the first
    /// contact (success) or on touching a wall or obstacle (failure). Primary metric: success (0 or 1).
    TouchAny,
    /// Seed 001's second goal: touch the red block with the front (the pusher, or the body's front face)
    /// only. Terminates on the first contact, a success only if it was with the front, or on touching a
    /// wall or obstacle. Primary metric: success (0 or 1).
    TouchFront,
}

impl TaskKind {
    /// The primary metric's name and unit, e.g. `("distance_without_collision", "m")`.
    pub fn primary_metric(self) -> (&'static str, &'static str) {
        match self {
            TaskKind::Avoid => ("distance_without_collision", "m"),
            TaskKind::Collect => ("food_collected", "blocks"),
            TaskKind::PushHome => ("delivered", "0/1"),
            TaskKind::TouchAny | TaskKind::TouchFront => ("success", "0/1"),
        }
    }
}

/// Where obstacles and food are placed from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
pub enum Layout {
    /// A new layout from every episode's seed.
    PerEpisode,
    /// The same layout every episode, from this seed (the robot's heading and noise still follow the
    /// episode seed).
    Fixed(u64),
}

/// The robot's start heading.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
pub enum StartHeading {
    /// Uniform in [-pi, pi) from the episode seed.
    Random,
    /// This heading in degrees (0 = +x, counter-clockwise).
    Degrees(f64),
}

/// IR sensor noise.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
pub enum IrNoise {
    /// Readings are exact.
    Off,
    /// Each reading is multiplied by `max(0, 1 + std * N(0, 1))`, from the episode's noise stream.
    Multiplicative {
        /// The standard deviation of the factor.
        std: f64,
    },
}

/// How one observation group is scaled before the agent sees it.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
pub enum Normalise {
    /// `value * scale`.
    Linear(f64),
    /// `ln(1 + value) * scale` (for IR readings, which span 0 to several hundred).
    Log1p(f64),
}

impl Normalise {
    pub(crate) fn apply(self, value: f64) -> f32 {
        match self {
            Normalise::Linear(scale) => (value * scale) as f32,
            Normalise::Log1p(scale) => (value.ln_1p() * scale) as f32,
        }
    }

    fn scale(self) -> f64 {
        match self {
            Normalise::Linear(s) | Normalise::Log1p(s) => s,
        }
    }
}

/// One group of observation values, in the order the task file lists them.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
pub enum ObservationPart {
    /// The 8 IR readings in Robobo's order (see [`crate::SIGNAL_NAMES`]), normalised.
    Ir(Normalise),
    /// The last action's wheel commands (left, right), -100..100, normalised.
    Wheels(Normalise),
    /// The camera's green fraction per vertical third (left, centre, right), 0..100, normalised.
    GreenThirds(Normalise),
    /// Red present in the bottom third of the camera image: 0 or 1.
    RedBottom,
    /// The camera's red fraction per vertical third (left, centre, right), 0..100, normalised.
    RedThirds(Normalise),
    /// Seed 001's pixel observation: the camera image in grayscale (luma `0.299 R + 0.587 G + 0.114 B`
    /// of [`crate::render_camera`]'s colours, divided by 255), row by row from the top, for the last
    /// `frames` steps, oldest first (after a reset every frame is the first image). It must be the
    /// observation's only part: `frames x camera.height x camera.width` values, channels first.
    Pixels {
        /// Frames stacked, 1..=8 (the seed's 4).
        frames: u32,
    },
}

impl ObservationPart {
    /// How many values this part contributes (for [`ObservationPart::Pixels`], the frames: its length
    /// also depends on the camera, see [`Task::observation_len`]).
    pub fn value_count(self) -> usize {
        match self {
            ObservationPart::Pixels { frames } => frames as usize,
            ObservationPart::Ir(_) => 8,
            ObservationPart::Wheels(_) => 2,
            ObservationPart::GreenThirds(_) | ObservationPart::RedThirds(_) => 3,
            ObservationPart::RedBottom => 1,
        }
    }
}

/// A named pair of wheel commands.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ActionSpec {
    /// The action's name, e.g. `forward_left`.
    pub name: String,
    /// Left wheel command, -100..100.
    pub left: f64,
    /// Right wheel command, -100..100.
    pub right: f64,
}

mod raw {
    //! The file's shape: plain serde structs, every field named, unknown fields rejected.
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

/// Physics stepping. Default: `dt` 0.05 s and `action_duration` 0.3 s, i.e. 6 physics steps per agent
/// step, 12 cm of travel at full speed: one action is a visible move, like the course's
/// `move(l, r, 300)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PhysicsSpec {
    /// The fixed physics step (s).
    pub dt: f64,
    /// How long an action holds its wheel speeds (s); a whole number of `dt`.
    pub action_duration: f64,
    /// `action_duration / dt`.
    pub substeps: u32,
}

impl Default for PhysicsSpec {
    fn default() -> Self {
        Self {
            dt: 0.05,
            action_duration: 0.3,
            substeps: 6,
        }
    }
}

/// Static obstacles: boxes with seeded sizes and orientations, kept out of a circle around the start.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObstacleSpec {
    /// How many.
    pub count: u32,
    /// Smallest side (m).
    pub min_size: f64,
    /// Largest side (m).
    pub max_size: f64,
    /// Height (m), for the camera.
    pub height: f64,
    /// No obstacle within this distance of the start (m).
    pub clear_radius: f64,
}

/// Green food blocks (square, static until collected).
#[derive(Debug, Clone, PartialEq)]
pub struct FoodSpec {
    /// How many.
    pub count: u32,
    /// Side (m).
    pub size: f64,
    /// Height (m).
    pub height: f64,
    /// Explicit centres (m) instead of seeded cells; as many as `count`.
    pub positions: Option<Vec<(f64, f64)>>,
}

/// The red pushable block.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BlockSpec {
    /// Side (m).
    pub size: f64,
    /// Height (m).
    pub height: f64,
    /// Mass (kg).
    pub mass: f64,
    /// Contact friction coefficient with the robot and walls.
    pub friction: f64,
    /// Floor friction as linear and angular velocity damping (1/s).
    pub floor_damping: f64,
    /// Distance from the start (m): uniform in this range.
    pub distance: (f64, f64),
    /// Bearing from the start heading: uniform in +-this (deg).
    pub bearing_deg: f64,
}

/// The green target floor area (square, axis-aligned).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TargetSpec {
    /// Side (m).
    pub size: f64,
    /// Distance of its centre from the block (m): uniform in this range.
    pub distance_from_block: (f64, f64),
    /// Direction from the block, relative to the start-to-block direction: uniform in +-this (deg).
    pub bearing_deg: f64,
}

/// The IR sensors' fan of rays and noise.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IrSpec {
    /// Longest distance a ray detects (m).
    pub range: f64,
    /// Rays per sensor (odd counts include the axis).
    pub rays: u32,
    /// Total fan angle (deg); rays are spread evenly across it.
    pub fan_deg: f64,
    /// Noise model.
    pub noise: IrNoise,
}

/// The front camera.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraSpec {
    /// Image width (px).
    pub width: u32,
    /// Image height (px).
    pub height: u32,
    /// Horizontal field of view (deg); the vertical one follows from the aspect ratio.
    pub hfov_deg: f64,
    /// Pan (deg, + = left).
    pub pan_deg: f64,
    /// Tilt (deg, - = down).
    pub tilt_deg: f64,
    /// Height of the lens above the floor (m).
    pub mount_height: f64,
}

/// A validated task: every field in range, ready for [`crate::Env::new`].
#[derive(Debug, Clone, PartialEq)]
pub struct Task {
    /// The task's name.
    pub name: String,
    /// Where it was loaded from (a path or the origin name given).
    pub origin: String,
    /// Which task.
    pub kind: TaskKind,
    /// Side of the square arena, inside the walls (m).
    pub arena_size: f64,
    /// Wall height (m).
    pub wall_height: f64,
    /// Physics stepping.
    pub physics: PhysicsSpec,
    /// Agent steps before `truncated`.
    pub time_limit: u32,
    /// Layout seeding.
    pub layout: Layout,
    /// Start heading.
    pub start_heading: StartHeading,
    /// Static obstacles, if any.
    pub obstacles: Option<ObstacleSpec>,
    /// Food, if any.
    pub food: Option<FoodSpec>,
    /// The pushable block, if any.
    pub block: Option<BlockSpec>,
    /// The target area, if any (requires a block).
    pub target: Option<TargetSpec>,
    /// Whether the robot carries the U-shaped pusher.
    pub pusher: bool,
    /// IR sensors.
    pub ir: IrSpec,
    /// Camera.
    pub camera: CameraSpec,
    /// The action set.
    pub actions: Vec<ActionSpec>,
    /// The observation's parts, in order.
    pub observation: Vec<ObservationPart>,
}

impl Task {
    /// Loads and validates a task file.
    pub fn from_path(path: impl AsRef<Path>) -> Result<Task, SimError> {
        let path = path.as_ref();
        let source = SimError::read_source(path)?;
        Task::from_ron_str(&source, &path.display().to_string())
    }

    /// Parses and validates a task from RON text; `origin_name` names it in errors.
    pub fn from_ron_str(source: &str, origin_name: &str) -> Result<Task, SimError> {
        let raw: raw::Task = ron::from_str(source).map_err(|e| {
            SimError::new(ErrorKind::Parse {
                origin: origin_name.to_owned(),
                line: e.span.start.line,
                column: e.span.start.col,
                message: e.code.to_string(),
            })
        })?;
        compile(raw, source, origin_name)
    }

    /// The observation's length.
    pub fn observation_len(&self) -> usize {
        let frame = self.camera.width as usize * self.camera.height as usize;
        self.observation
            .iter()
            .map(|p| match p {
                ObservationPart::Pixels { frames } => *frames as usize * frame,
                other => other.value_count(),
            })
            .sum()
    }

    /// With a pixel observation, its `(frames, height, width)`.
    pub fn pixel_shape(&self) -> Option<(usize, usize, usize)> {
        self.observation.iter().find_map(|p| match p {
            ObservationPart::Pixels { frames } => Some((
                *frames as usize,
                self.camera.height as usize,
                self.camera.width as usize,
            )),
            _ => None,
        })
    }

    /// The action names, in index order.
    pub fn action_names(&self) -> Vec<&str> {
        self.actions.iter().map(|a| a.name.as_str()).collect()
    }

    /// Checks the rules a task file must obey (ranges, counts, consistency) on a task built or changed
    /// in code; [`crate::Env::new`] calls it. The error names the field, without a file position (the
    /// task has no file), e.g. `my task: field `observation`: part 0: Pixels frames must be in 1..=8
    /// (got 0)`.
    pub fn validate(&self) -> Result<(), SimError> {
        check(self, &|field, message| {
            SimError::invalid_in_code(&self.origin, field, message)
        })
    }
}

/// The raw file's values in the validated shape, then [`check`]ed with errors located in `source`.
fn compile(raw: raw::Task, source: &str, origin: &str) -> Result<Task, SimError> {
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
    };
    check(&task, &|field, message| {
        SimError::invalid(origin, source, field, message)
    })?;
    Ok(task)
}

/// The largest `time_limit` a task may set (agent steps per episode): an episode's work is bounded by it.
pub const MAX_TIME_LIMIT: u32 = 1_000_000;
/// The most food blocks a task may place (seeded or at explicit positions).
pub const MAX_FOOD: u32 = 1_000;
/// The most actions a task may declare.
pub const MAX_ACTIONS: usize = 256;
/// The most parts an observation may list.
pub const MAX_OBSERVATION_PARTS: usize = 64;

/// Every range and consistency rule of a task; `bad(field, message)` makes the error, located in a file or
/// not. Shared by loading ([`Task::from_ron_str`]) and [`Task::validate`], so a task built in code obeys
/// the same rules as one read from a file. Every size and count has an upper bound, and sums are
/// computed without overflow, so the work a valid task asks for (placements, rays, pixels, steps) is
/// bounded.
fn check(task: &Task, bad: &dyn Fn(&str, String) -> SimError) -> Result<(), SimError> {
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

    if let Some(o) = task.obstacles {
        let min_size = positive("obstacles.min_size", o.min_size)?;
        in_range(
            "obstacles.max_size",
            o.max_size,
            min_size,
            crate::world::CELL * 0.7,
        )?;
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
        in_range("food.size", f.size, 0.01, crate::world::CELL * 0.7)?;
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
    match task.kind {
        TaskKind::Collect if task.food.as_ref().is_none_or(|f| f.count == 0) => {
            return Err(bad("food", "a Collect task needs `food` with count >= 1".into()));
        }
        TaskKind::PushHome if task.target.is_none() => {
            return Err(bad(
                "target",
                "a PushHome task needs a `block` and a `target`".into(),
            ));
        }
        TaskKind::TouchAny | TaskKind::TouchFront if task.block.is_none() => {
            return Err(bad("block", "a touch task needs a `block` to touch".into()));
        }
        _ => {}
    }
    // Obstacles and food share the placement grid's free cells. The sum is taken in u64: two u32
    // counts near u32::MAX must not wrap into a small number that passes.
    let cells = crate::world::free_cell_count(arena_size, task.obstacles.map_or(0.35, |o| o.clear_radius));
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
                crate::world::CELL
            ),
        ));
    }

    in_range("ir.range", task.ir.range, 0.02, 1.0)?;
    in_range("ir.rays", f64::from(task.ir.rays), 1.0, 15.0)?;
    in_range("ir.fan_deg", task.ir.fan_deg, 0.0, 90.0)?;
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
            && !(n.scale().is_finite() && n.scale() > 0.0)
        {
            return Err(bad(
                "observation",
                format!(
                    "part {i}: the normalisation scale must be positive (got {})",
                    n.scale()
                ),
            ));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn collect() -> Task {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/tasks/collect.ron");
        Task::from_path(path).unwrap()
    }

    fn refused(task: &Task) -> SimError {
        match crate::Env::new(task) {
            Ok(_) => panic!("Env::new accepted an invalid task"),
            Err(e) => e,
        }
    }

    #[test]
    fn a_task_changed_in_code_is_checked_by_env_new() {
        let mut task = collect();
        task.observation = vec![ObservationPart::Pixels { frames: 0 }];
        let error = refused(&task);
        assert_eq!(
            error.to_string(),
            format!(
                "{}: field `observation`: part 0: Pixels frames must be in 1..=8 (got 0)",
                task.origin
            )
        );
        assert!(matches!(
            error.kind(),
            ErrorKind::Invalid {
                line: 0,
                column: 0,
                ..
            }
        ));

        let mut task = collect();
        task.physics.substeps = 7; // 0.3 s is 6 steps of 0.05 s
        let error = refused(&task).to_string();
        assert!(
            error.ends_with(
                "field `physics.action_duration`: must be a whole number of physics steps of 0.05 s (got 0.3)"
            ),
            "{error}"
        );

        let mut task = collect();
        task.food.as_mut().unwrap().count = u32::MAX;
        task.obstacles = Some(ObstacleSpec {
            count: u32::MAX,
            min_size: 0.1,
            max_size: 0.15,
            height: 0.1,
            clear_radius: 0.35,
        });
        let error = refused(&task).to_string();
        assert!(
            error.contains("field `food.count`: must be at most 1000 (got 4294967295)"),
            "{error}"
        );
        task.food.as_mut().unwrap().count = 3;
        let error = refused(&task).to_string();
        assert!(
            error.contains("field `food.count`: 4294967298 obstacles and food do not fit"),
            "{error}"
        );
        assert!(crate::Env::new(&collect()).is_ok());
    }

    #[test]
    fn sizes_and_counts_have_upper_bounds() {
        let text = std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../scenarios/tasks/collect.ron"
        ))
        .unwrap();
        let cases = [
            (
                "time_limit: 300,",
                "time_limit: 1000001,",
                "field `time_limit`: must be in 1..=1000000 (got 1000001)",
            ),
            (
                "count: 7,",
                "count: 1001,",
                "field `food.count`: must be at most 1000 (got 1001)",
            ),
        ];
        for (from, to, message) in cases {
            assert!(text.contains(from));
            let error = Task::from_ron_str(&text.replacen(from, to, 1), "t.ron")
                .unwrap_err()
                .to_string();
            assert!(error.starts_with("t.ron:") && error.ends_with(message), "{error}");
        }
    }
}
