//! Tasks declared in RON, by concern: the validated [`Task`] and its parts (here), the file's shape and
//! its compilation (`file.rs`), the rules of a valid task (`check.rs`). What a task kind means lives in
//! `kind/`, the placement grid in `placement.rs`.

pub use crate::wall::WallSpec;
use std::path::Path;

use serde::Deserialize;

use crate::error::{ErrorKind, SimError};
pub use crate::kind::TaskKind;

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

mod check;
mod file;
#[cfg(test)]
mod tests;

use check::check;
pub use check::{
    MAX_ACTIONS, MAX_FOOD, MAX_NORMALISATION_SCALE, MAX_OBSERVATION_PARTS, MAX_TIME_LIMIT, MAX_WALLS,
    MIN_WALL_THICKNESS, WALL_START_CLEARANCE,
};
use file::{compile, raw};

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
    /// Rays per sensor (odd counts include the axis) of the planar fan.
    pub rays: u32,
    /// Total fan angle (deg) of the planar fan; rays are spread evenly across it.
    pub fan_deg: f64,
    /// Noise model.
    pub noise: IrNoise,
    /// Rays in three dimensions in place of the planar fan (`rays` and `fan_deg` then only draw the rays
    /// of top-down frames). Task files always give a planar fan (`None`); the course interface of the
    /// Python package sets a grid.
    pub grid: Option<IrGrid>,
}

impl IrSpec {
    /// How many rays each sensor casts.
    pub fn rays_per_sensor(&self) -> u32 {
        match self.grid {
            Some(g) => g.columns * g.rows,
            None => self.rays,
        }
    }
}

/// A grid of `columns x rows` rays per sensor, cast in three dimensions: each ray's distance is to the
/// first wall, obstacle, food or block it meets below that item's height, or to the floor, whichever is
/// nearer, so that sensors pointing down read the floor, as the course's simulator's do. The Robobo's makers'
/// Gazebo model lays its IR rays out this way (4 x 4 rays, `0.1288 * d^-1.7887` summed over them).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IrGrid {
    /// Rays across, spread evenly over `azimuth_rad` (rad, + = left, in each sensor's frame).
    pub columns: u32,
    /// The first and last column's angle (rad).
    pub azimuth_rad: (f64, f64),
    /// Rays up, spread evenly over `elevation_rad` (rad, + = up, before the sensor's pitch).
    pub rows: u32,
    /// The first and last row's angle (rad).
    pub elevation_rad: (f64, f64),
    /// Each sensor's height above the floor (m), in Robobo's sensor order ([`crate::IR_SENSORS`]).
    pub height: [f64; 8],
    /// Each sensor's downward pitch (rad, + = down), in Robobo's sensor order.
    pub pitch_rad: [f64; 8],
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
    /// Static interior walls at fixed places (empty: none).
    pub walls: Vec<WallSpec>,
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
    /// Domain randomization: the ranges each episode's robot and world are drawn from; `None` (the
    /// default) draws nothing and changes nothing.
    pub randomize: Option<crate::Randomization>,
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

    /// Whether the camera's colour features are zero whatever it sees, so that rendering it can change
    /// nothing: no food and no target area (green), no block (red), and no pixel observation.
    pub fn camera_sees_no_colour(&self) -> bool {
        self.food.as_ref().is_none_or(|f| f.count == 0)
            && self.target.is_none()
            && self.block.is_none()
            && self.pixel_shape().is_none()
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
