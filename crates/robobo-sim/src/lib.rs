//! robobo-sim: a deterministic 2D Robobo world on rapier2d, thousands of times faster than real time.
//!
//! The robot (a differential drive with the manufacturer's dimensions, 8 IR sensors, a front colour
//! camera and an optional U-shaped pusher) lives in a walled square arena with seeded static
//! obstacles, green food blocks, a red pushable block and a green target floor area. Tasks are
//! declared in RON ([`Task::from_path`]) and run through a Gymnasium-style [`Env`]:
//! [`Env::reset`] with a seed, [`Env::step`] with an action index, `terminated` (the task's own end)
//! kept apart from `truncated` (the time limit). Besides the agent's observation, every step fills a
//! named table of ground-truth signals ([`SIGNAL_NAMES`], the same for every task) for reward
//! functions, and [`Env::episode_metrics`] gives the task metric, which never depends on a reward.
//!
//! - **Drive.** An action holds its wheel commands (-100..100, 100 = 0.40 m/s at the rim) for the
//!   task's action duration: by default 0.3 s, six rapier steps of 0.05 s, 12 cm at full speed. The
//!   motors are ideal (the commanded unicycle velocity is imposed each physics step, the contact solver
//!   then stops the robot at walls and shares its momentum with a pushed block).
//! - **Continuous drive.** [`Env::drive`] holds any wheel commands for a duration in simulated ms (the
//!   course's `move_blocking(left_speed, right_speed, millis)`), through the same drive loop as
//!   [`Env::step`]; with [`Env::sim_time`], [`Env::wheel_angles`] (encoders), [`Env::robot_pose`],
//!   [`Env::set_robot_pose`], [`Env::set_camera_pan_tilt`] and an on-demand camera
//!   ([`Env::set_camera_on_demand`]) it is the simulator under robobo-py's `SimulationRobobo`.
//! - **IR.** Each sensor casts a fan of rays (task `ir`) at walls, obstacles, food and the block: reading = sum over rays hitting within range of
//!   `0.1288 * d^-1.7887`, d in metres clamped at 1 cm; larger is closer. One ray: 140.9 at 2 cm,
//!   27.36 at 5 cm, 7.918 at 10 cm. Optional seeded multiplicative noise. In place of the planar fan an
//!   [`IrGrid`] casts a grid of rays in three dimensions that also see the floor (the course interface's
//!   16 rays per sensor).
//! - **Camera.** A pinhole camera ray-cast per column against walls, obstacles and blocks with their
//!   heights and per row against the floor and its target area ([`CameraImage`]); features are the
//!   green and red fraction per vertical third and red/green in the bottom third ([`CameraFeatures`]).
//!   A task with nothing green or red and no pixel observation ([`Task::camera_sees_no_colour`]: avoid,
//!   explore) skips the render at every step, whose features could only be zero;
//!   [`Env::camera_image`] still renders its frame for pictures.
//! - **Collisions.** The robot touches a wall or obstacle when its body or pusher is within 2 mm of it;
//!   a collision never ends an episode (it is counted: `collided`, `collisions`), except in the touch
//!   tasks.
//! - **Touch tasks** (seed 001, [`TaskKind::TouchAny`], [`TaskKind::TouchFront`]): the first contact with
//!   the block (body or pusher within 2 mm, read after every physics step: `contact`, and which part:
//!   `contact_front`, `contact_other`) or a wall or obstacle hit (`wall_hit` for walls) ends the episode;
//!   the metric is success (0/1).
//! - **Pixels.** [`ObservationPart::Pixels`] observes the camera image in grayscale, the last frames
//!   stacked oldest first (seed 001's camera agent).
//! - **Determinism.** Every random draw comes from ChaCha8 streams seeded by the episode seed (layout,
//!   start heading, IR noise); rapier runs single-threaded with `enhanced-determinism`. Same seed and
//!   actions give a bit-identical trajectory; the tests pin a digest of one per task.
//! - **Pictures.** [`render_top_down`], [`render_camera`], [`render_frame`] (top-down with the camera
//!   inset), [`save_png`] and [`GifRecorder`].
//! - **Grasp (seed 000).** A separate, arena-free model ([`GraspTask`] from `scenarios/tasks/grasp.ron`,
//!   [`GraspEnv`]): a gripper closes on a delicate object with one of a few pressures and lifts it at one
//!   of a few speeds; it slips below a threshold that grows with the speed and is crushed above a
//!   breaking threshold (both jittered per attempt); discrete states for a tabular learner and its own
//!   signal table ([`GRASP_SIGNAL_NAMES`]).
//!
//! ```
//! use robobo_sim::{Env, Task, SIGNAL_NAMES};
//!
//! let src = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/tasks/avoid.ron"))?;
//! let task = Task::from_ron_str(&src, "avoid.ron")?;
//! let mut env = Env::new(&task)?;
//! let first = env.reset(7).to_vec();
//! assert_eq!(first.len(), env.observation_len());
//! let forward = env.action_names().iter().position(|&a| a == "forward_left").unwrap_or(0);
//! let result = env.step(forward)?;
//! assert!(!result.terminated); // avoid never terminates; it truncates at the time limit
//! let travelled = env.signals()[SIGNAL_NAMES.iter().position(|&n| n == "distance_travelled").unwrap()];
//! assert!(travelled > 0.0);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used, clippy::panic))]
#![deny(missing_docs)]

mod check;
mod coverage;
mod env;
mod error;
mod geometry;
mod grasp;
pub mod interface;
mod kind;
mod metrics;
mod placement;
mod randomize;
mod render;
mod robot;
mod sensors;
mod signals;
mod task;
mod vec_env;
mod wall;
mod world;

pub use check::{CheckReport, check_env};
pub use coverage::{COVERAGE_CELL, Coverage};
pub use env::{Env, StepResult};
pub use error::{ErrorKind, SimError};
pub use grasp::{
    GRASP_SIGNAL_NAMES, GraspEnv, GraspOutcome, GraspStage, GraspStep, GraspTask, MAX_GRASP_LEVELS,
    MAX_GRASP_VALUE, MAX_TOUCH_BUCKETS,
};
pub use metrics::EpisodeMetrics;
pub use randomize::{Deviations, MAX_LATENCY, Randomization, Range};
pub use render::{GifRecorder, render_camera, render_frame, render_top_down, save_png};
pub use robot::{IR_SENSORS, IrPose, ir_intensity, wheel_kinematics};
pub use sensors::{CameraFeatures, CameraImage, Material};
pub use signals::{NUM_SIGNALS, SIGNAL_NAMES, signal_index};
pub use task::{
    ActionSpec, BlockSpec, CameraSpec, FoodSpec, IrGrid, IrNoise, IrSpec, Layout, MAX_ACTIONS, MAX_FOOD,
    MAX_NORMALISATION_SCALE, MAX_OBSERVATION_PARTS, MAX_TIME_LIMIT, MAX_WALLS, MIN_WALL_THICKNESS, Normalise,
    ObservationPart, ObstacleSpec, PhysicsSpec, StartHeading, TargetSpec, Task, TaskKind,
    WALL_START_CLEARANCE, WallSpec,
};
pub use vec_env::VecEnv;

/// The robot's published dimensions and sensor model (SI units).
pub mod robobo {
    pub use crate::robot::{
        BODY_BACK, BODY_FRONT, BODY_LENGTH, BODY_WIDTH, CAMERA_X, GAZEBO_IR_GRID, IR_EXPONENT, IR_GAIN,
        IR_MIN_DISTANCE, MASS, MAX_SPEED, PUSHER_INNER_WIDTH, PUSHER_LENGTH, PUSHER_THICKNESS, TRACK,
        WHEEL_RADIUS,
    };
}
