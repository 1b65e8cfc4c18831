//! The learning-machines course's simulated Robobo (`robobo_interface.SimulationRobobo`), on robobo-sim:
//! the state and every computation behind `robobo_lab.SimulationRobobo` (python/robobo_lab/robobo.py only
//! converts to and from the course's dataclasses and enums).
//!
//! Written from the course interface's documented behaviour (`IRobobo` in
//! `ci-group/learning_machines_robobo`, `robobo_interface/base.py`, and its CoppeliaSim Lua scripts):
//! wheel commands -100..100 held for `millis` of simulated time, IR in the course's order and scale,
//! phone pan 11..343 and tilt 26..109 in degrees, wheel encoders in whole degrees.

use numpy::{PyArray3, PyArrayMethods};
use pyo3::exceptions::{PyAttributeError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use robobo_sim::interface::COURSE_IR;
use robobo_sim::robobo::GAZEBO_IR_GRID;
use robobo_sim::{Env, IR_SENSORS, Task};

use crate::compose;
use crate::raise;

/// The simulator's run state, as CoppeliaSim's.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum State {
    Stopped,
    Running,
    Paused,
}

/// One simulated Robobo in one arena task, driven by the course interface's calls.
///
/// The state and computations behind ``robobo_lab.SimulationRobobo``, which converts to and from the
/// course's data classes; use that class unless you need the raw tuples. Units are the course's:
/// wheel speeds -100..100, durations in ms (``sleep``: s), phone pan and tilt in degrees, positions in
/// m, the world orientation in rad. The IR sensors use the course's 16-ray layout (``course_ir_layout``),
/// not the task's own. Like CoppeliaSim, it starts stopped.
///
/// Args:
///     task (str): An arena task name (see ``task_names``) or a path to a task ``.ron`` file.
///     seed (int): The episode's seed (0..2**64-1): the arena's layout and the robot's start.
///
/// Raises:
///     ValueError: An unknown task name (the message lists the valid ones) or a task file that does not
///         load.
///     OverflowError: ``seed`` is negative or does not fit 64 bits.
#[pyclass(module = "robobo_lab._native", unsendable)]
pub struct NativeRobobo {
    env: Env,
    seed: u64,
    state: State,
    /// The encoders' reference (whole degrees; left, right), set by `reset_wheels`.
    wheel_reference: (f64, f64),
    /// The phone's pan and tilt in the course's degrees (pan 180 and tilt 90 look straight ahead).
    pan: f64,
    tilt: f64,
    /// The phone's position at the last two `read_accel` calls (m).
    accel_history: [(f64, f64); 2],
}

fn runtime(what: &str) -> PyErr {
    PyRuntimeError::new_err(format!("Cannot {what} when simulation is not running"))
}

fn sim_error(e: robobo_sim::SimError) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// The phone pan as the camera's pan (deg, + = left): the course's pan joint turns by `180 - pan`.
fn camera_pan(pan: f64) -> f64 {
    180.0 - pan
}

/// The phone tilt as the camera's tilt (deg, - = down): 90 looks level, the course's rest tilt 70 looks
/// 20 degrees down (the tasks' camera).
fn camera_tilt(tilt: f64) -> f64 {
    tilt - 90.0
}

/// How long the course's pan motor takes to turn by `angle` deg at `speed` (1..100): its Lua script's
/// fitted time `(angle - a(v)) / b(v)` (s).
fn pan_seconds(angle: f64, v: f64) -> f64 {
    let a = -0.000020 * v.powi(3) + 0.001064 * v * v - 0.330338 * v - 0.890735;
    let b = -0.000031 * v.powi(3) + 0.003877 * v * v + 0.847465 * v + 8.054684;
    ((angle - a) / b).max(0.0)
}

/// How long the course's tilt motor takes to turn by `angle` deg at `speed` (1..100), as [`pan_seconds`].
fn tilt_seconds(angle: f64, v: f64) -> f64 {
    let a = -0.000088 * v.powi(3) + 0.012325 * v * v - 0.549530 * v + 4.737946;
    let b = 0.000014 * v.powi(3) - 0.002598 * v * v + 0.480940 * v + 3.181534;
    ((angle - a) / b).max(0.0)
}

/// The longest simulated time one call may advance (ms): an hour, 72,000 physics steps at 0.05 s.
const MAX_MILLIS: f64 = 3_600_000.0;

/// `millis` if it is a duration one call may advance: finite, 0..[`MAX_MILLIS`].
fn duration(name: &str, millis: f64, unit: f64) -> PyResult<f64> {
    let ms = finite(name, millis)? * unit;
    if (0.0..=MAX_MILLIS).contains(&ms) {
        Ok(ms)
    } else {
        Err(PyValueError::new_err(format!(
            "{name} must lie in 0..{} (got {millis})",
            MAX_MILLIS / unit
        )))
    }
}

fn finite(name: &str, value: f64) -> PyResult<f64> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(PyValueError::new_err(format!(
            "{name} must be a finite number (got {value})"
        )))
    }
}

impl NativeRobobo {
    fn require_running(&self, what: &str) -> PyResult<()> {
        if self.state == State::Running {
            Ok(())
        } else {
            Err(runtime(what))
        }
    }

    /// Holds the wheels still for `seconds` of simulated time (a blocking pan or tilt, or `sleep`).
    fn wait(&mut self, seconds: f64) -> PyResult<()> {
        self.env.drive(0.0, 0.0, seconds * 1000.0).map_err(sim_error)?;
        Ok(())
    }

    fn wheel_degrees(&self) -> (f64, f64) {
        let (l, r) = self.env.wheel_angles();
        (l.to_degrees(), r.to_degrees())
    }

    /// The initial phone pose from the task's camera, and the episode from the seed.
    fn restart(&mut self) {
        self.env.reset(self.seed);
        let camera = self.env.task().camera;
        self.pan = 180.0 - camera.pan_deg;
        self.tilt = camera.tilt_deg + 90.0;
        self.wheel_reference = (0.0, 0.0);
        let (x, y, _) = self.env.robot_pose();
        self.accel_history = [(x, y); 2];
    }
}

#[pymethods]
impl NativeRobobo {
    /// Builds the robot in ``task``'s episode ``seed``, stopped; see the class's documentation.
    #[new]
    #[pyo3(signature = (task = "collect", seed = 0))]
    fn new(task: &str, seed: u64) -> PyResult<Self> {
        let mut t: Task = compose::load_task(task).map_err(raise)?;
        t.ir = COURSE_IR;
        let mut env = Env::new(&t).map_err(sim_error)?;
        // The camera renders when read_image_front asks, not after every move.
        env.set_camera_on_demand(true);
        let mut robobo = NativeRobobo {
            env,
            seed,
            state: State::Stopped,
            wheel_reference: (0.0, 0.0),
            pan: 180.0,
            tilt: 70.0,
            accel_history: [(0.0, 0.0); 2],
        };
        robobo.restart();
        Ok(robobo)
    }

    /// str: The task's name (the name in its file, not the path).
    #[getter]
    fn task_name(&self) -> String {
        self.env.task().name.clone()
    }

    /// int: The episode's seed.
    #[getter]
    fn seed(&self) -> u64 {
        self.seed
    }

    /// Starts the simulation, or resumes it when paused.
    fn play_simulation(&mut self) {
        self.state = State::Running;
    }

    /// Pauses a running simulation (no effect when stopped).
    fn pause_simulation(&mut self) {
        if self.state == State::Running {
            self.state = State::Paused;
        }
    }

    /// Stops the simulation and restores the scene.
    ///
    /// As CoppeliaSim restores the scene when it stops, the next ``play_simulation`` starts the same
    /// episode (the seed's) again from time 0.
    fn stop_simulation(&mut self) {
        self.state = State::Stopped;
        self.restart();
    }

    /// Whether the simulation runs.
    ///
    /// Returns:
    ///     bool: True between ``play_simulation`` and ``pause_simulation`` or ``stop_simulation``.
    fn is_running(&self) -> bool {
        self.state == State::Running
    }

    /// Whether the simulation is stopped.
    ///
    /// Returns:
    ///     bool: True at the start and after ``stop_simulation``.
    fn is_stopped(&self) -> bool {
        self.state == State::Stopped
    }

    /// Whether the simulation is paused.
    ///
    /// Returns:
    ///     bool: True after ``pause_simulation`` of a running simulation, until it plays or stops.
    fn is_paused(&self) -> bool {
        self.state == State::Paused
    }

    /// Holds the wheel speeds for a time, then stops the wheels.
    ///
    /// Advances simulated time by ``millis`` (rounded up to whole 50 ms physics steps) and returns at
    /// once in wall time.
    ///
    /// Args:
    ///     left_speed (float): The left wheel's speed, -100..100 (clamped; 100 is 0.40 m/s at the rim,
    ///         negative is backward).
    ///     right_speed (float): The right wheel's speed, as ``left_speed``.
    ///     millis (float): How long to hold them, in ms of simulated time, 0..3,600,000.
    ///
    /// Raises:
    ///     RuntimeError: The simulation is not running (``play_simulation`` first).
    ///     ValueError: A speed is not finite, or ``millis`` is not finite or out of range.
    fn move_blocking(&mut self, left_speed: f64, right_speed: f64, millis: f64) -> PyResult<()> {
        self.require_running("move wheels")?;
        finite("left_speed", left_speed)?;
        finite("right_speed", right_speed)?;
        let millis = duration("millis", millis, 1.0)?;
        self.env
            .drive(left_speed, right_speed, millis)
            .map_err(sim_error)?;
        Ok(())
    }

    /// Makes the current wheel encoder positions the new zero of ``read_wheels``.
    ///
    /// Raises:
    ///     RuntimeError: The simulation is not running (``play_simulation`` first).
    fn reset_wheels(&mut self) -> PyResult<()> {
        self.require_running("reset wheels")?;
        let (l, r) = self.wheel_degrees();
        self.wheel_reference = (l.floor(), r.floor());
        Ok(())
    }

    /// The wheel encoders.
    ///
    /// Returns:
    ///     tuple[int, int, int, int]: ``(wheel_pos_r, wheel_pos_l, wheel_speed_r, wheel_speed_l)``: the
    ///     encoder positions in whole degrees since ``reset_wheels`` (the commanded rotation: a blocked
    ///     robot's wheels slip), and the speeds of a move in progress, always 0 (every move has ended
    ///     when its call returns, as blocking moves end in the course simulator).
    fn read_wheels(&self) -> (i64, i64, i64, i64) {
        let (l, r) = self.wheel_degrees();
        let (rl, rr) = self.wheel_reference;
        ((r - rr).floor() as i64, (l - rl).floor() as i64, 0, 0)
    }

    /// The 8 IR sensors' readings.
    ///
    /// Returns:
    ///     list[float]: In the course's order BackL, BackR, FrontL, FrontR, FrontC, FrontRR, BackC,
    ///     FrontLL; each the sum over its 16 rays of ``0.1288 * d ** -1.7887`` (``d`` in m, at least
    ///     0.01; a ray that meets nothing within 0.4 m adds 0). Larger is closer; the floor alone gives
    ///     about 6 for level sensors and 55 for the pitched ones (FrontL, FrontR, BackC).
    fn read_irs(&self) -> Vec<f64> {
        self.env.ir().to_vec()
    }

    /// The front camera's image, rendered now.
    ///
    /// Returns:
    ///     numpy.ndarray: uint8, shape ``(H, W, 3)`` (the task's camera resolution), in OpenCV's BGR
    ///     order, top row first.
    fn read_image_front<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyArray3<u8>>> {
        self.env.render_camera_now();
        let (w, h) = (
            self.env.task().camera.width as usize,
            self.env.task().camera.height as usize,
        );
        let bgr = self.env.camera_bgr();
        numpy::PyArray1::from_vec(py, bgr)
            .reshape([h, w, 3])
            .map_err(|e| PyValueError::new_err(e.to_string()))
    }

    /// Turns the phone holder to a pan angle.
    ///
    /// The wheels stand still for the course script's fitted duration of the turn (simulated time).
    ///
    /// Args:
    ///     pan_position (float): The target pan in the course's degrees, 180 looking ahead; clamped to
    ///         20..340, as the course's pan script clamps its joint to +-160.
    ///     pan_speed (float): 0..100 (clamped); 0 does nothing.
    ///
    /// Raises:
    ///     RuntimeError: The simulation is not running (``play_simulation`` first).
    ///     ValueError: An argument is not finite.
    fn set_phone_pan_blocking(&mut self, pan_position: f64, pan_speed: f64) -> PyResult<()> {
        self.require_running("set phone pan")?;
        let target = finite("pan_position", pan_position)?.clamp(20.0, 340.0);
        let speed = finite("pan_speed", pan_speed)?.clamp(0.0, 100.0);
        if speed > 0.0 {
            self.wait(pan_seconds((target - self.pan).abs(), speed))?;
            self.pan = target;
            self.env
                .set_camera_pan_tilt(camera_pan(self.pan), camera_tilt(self.tilt))
                .map_err(sim_error)?;
        }
        Ok(())
    }

    /// The phone holder's pan.
    ///
    /// Returns:
    ///     int: The pan in the course's degrees, whole (180 looks ahead).
    fn read_phone_pan(&self) -> i64 {
        self.pan.floor() as i64
    }

    /// Tilts the phone holder to a tilt angle.
    ///
    /// The wheels stand still for the course script's fitted duration of the turn (simulated time).
    ///
    /// Args:
    ///     tilt_position (float): The target tilt in the course's degrees, 90 looking level; clamped to
    ///         5..105, as the course's tilt script does.
    ///     tilt_speed (float): 0..100 (clamped); 0 does nothing.
    ///
    /// Raises:
    ///     RuntimeError: The simulation is not running (``play_simulation`` first).
    ///     ValueError: An argument is not finite.
    fn set_phone_tilt_blocking(&mut self, tilt_position: f64, tilt_speed: f64) -> PyResult<()> {
        self.require_running("set phone tilt")?;
        let target = finite("tilt_position", tilt_position)?.clamp(5.0, 105.0);
        let speed = finite("tilt_speed", tilt_speed)?.clamp(0.0, 100.0);
        if speed > 0.0 {
            self.wait(tilt_seconds((target - self.tilt).abs(), speed))?;
            self.tilt = target;
            self.env
                .set_camera_pan_tilt(camera_pan(self.pan), camera_tilt(self.tilt))
                .map_err(sim_error)?;
        }
        Ok(())
    }

    /// The phone holder's tilt.
    ///
    /// Returns:
    ///     int: The tilt in the course's degrees, whole (90 looks level).
    fn read_phone_tilt(&self) -> i64 {
        self.tilt.floor() as i64
    }

    /// The phone's orientation.
    ///
    /// Returns:
    ///     tuple[float, float, float]: ``(yaw, pitch, roll)`` in degrees: yaw the robot's heading plus
    ///     the pan (-180..180), pitch the camera's tilt from level (+ = up), roll 0 (the floor is flat).
    fn read_orientation(&self) -> (f64, f64, f64) {
        let (_, _, heading) = self.env.robot_pose();
        let yaw = heading.to_degrees() + camera_pan(self.pan);
        let yaw = (yaw + 180.0).rem_euclid(360.0) - 180.0;
        (yaw, camera_tilt(self.tilt), 0.0)
    }

    /// The phone's "acceleration", as the course's script computes it.
    ///
    /// Returns:
    ///     tuple[float, float, float]: ``(x, y, z)``: the second difference of the robot's position over
    ///     this call and the two before (m per call squared), z 0.
    fn read_accel(&mut self) -> (f64, f64, f64) {
        let (x, y, _) = self.env.robot_pose();
        let [(ax, ay), (bx, by)] = self.accel_history;
        self.accel_history = [(bx, by), (x, y)];
        (x - 2.0 * bx + ax, y - 2.0 * by + ay, 0.0)
    }

    /// Holds the wheels still for a time.
    ///
    /// Args:
    ///     seconds (float): Simulated time to wait, 0..3,600 s; returns at once in wall time.
    ///
    /// Raises:
    ///     RuntimeError: The simulation is not running (``play_simulation`` first).
    ///     ValueError: ``seconds`` is not finite or out of range.
    fn sleep(&mut self, seconds: f64) -> PyResult<()> {
        self.require_running("sleep")?;
        self.wait(duration("seconds", seconds, 1000.0)? / 1000.0)
    }

    /// The simulated time.
    ///
    /// Returns:
    ///     float: Seconds of simulated time since the episode started.
    fn get_sim_time(&self) -> f64 {
        self.env.sim_time()
    }

    /// The robot's position in the world.
    ///
    /// Returns:
    ///     tuple[float, float, float]: ``(x, y, z)`` in m, z 0 (the simulator is planar).
    fn get_position(&self) -> (f64, f64, f64) {
        let (x, y, _) = self.env.robot_pose();
        (x, y, 0.0)
    }

    /// The robot's orientation in the world.
    ///
    /// Returns:
    ///     tuple[float, float, float]: ``(yaw, pitch, roll)`` in rad: yaw the heading (0 along +x,
    ///     + = turned left), pitch and roll 0.
    fn get_orientation(&self) -> (f64, f64, f64) {
        let (_, _, heading) = self.env.robot_pose();
        (heading, 0.0, 0.0)
    }

    /// Teleports the robot, at rest.
    ///
    /// Args:
    ///     x (float): The position's x, in m.
    ///     y (float): The position's y, in m.
    ///     yaw (float): The heading, in rad.
    ///
    /// Raises:
    ///     ValueError: A value is not finite, or the point lies outside the arena.
    fn set_position(&mut self, x: f64, y: f64, yaw: f64) -> PyResult<()> {
        self.env.set_robot_pose(x, y, yaw).map_err(sim_error)
    }

    /// The food blocks collected so far in the episode.
    ///
    /// Returns:
    ///     int: The number collected (touched with the robot's front).
    ///
    /// Raises:
    ///     AttributeError: The task has no food, as the course's scenes without it raise.
    fn get_nr_food_collected(&self) -> PyResult<u32> {
        if self.env.task().food.is_none() {
            return Err(PyAttributeError::new_err(format!(
                "Cannot find any food in the scene (task {})",
                self.env.task().name
            )));
        }
        Ok(self.env.episode_metrics().food_collected)
    }

    /// The base's position: the task's target area.
    ///
    /// Returns:
    ///     tuple[float, float, float]: ``(x, y, z)`` in m, z 0.
    ///
    /// Raises:
    ///     AttributeError: The task has no target area, as the course's scenes without a base raise.
    fn get_base_position(&self) -> PyResult<(f64, f64, f64)> {
        let (x, y) = self.env.target_position().ok_or_else(|| self.no_base())?;
        Ok((x, y, 0.0))
    }

    /// Whether the base detects the food (the task's block) on it.
    ///
    /// Returns:
    ///     bool: True when the block lies in the target area.
    ///
    /// Raises:
    ///     AttributeError: The task has no target area or no block.
    fn base_detects_food(&self) -> PyResult<bool> {
        self.env.target_position().ok_or_else(|| self.no_base())?;
        if self.env.block_position().is_none() {
            return Err(PyAttributeError::new_err("Cannot find any food in the scene"));
        }
        Ok(self.env.episode_metrics().delivered)
    }

    /// robobo-lab's task metrics so far in the episode (not part of the course interface).
    ///
    /// Returns:
    ///     dict: ``moves`` (every move, sleep and blocking turn counts as one), ``collisions`` (moves
    ///     that touched a wall or obstacle), ``distance_travelled`` and ``distance_without_collision``
    ///     (m), ``food_collected`` (int), ``delivered`` (bool), ``cells_visited`` (int: the 10 cm cells
    ///     entered while touching nothing) and ``primary`` (float: the task's own metric, as a grid's
    ///     ``final_metric`` averages it).
    fn metrics<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let m = self.env.episode_metrics();
        let d = PyDict::new(py);
        d.set_item("moves", m.steps)?;
        d.set_item("collisions", m.collisions)?;
        d.set_item("distance_travelled", m.distance_travelled)?;
        d.set_item("distance_without_collision", m.distance_without_collision)?;
        d.set_item("food_collected", m.food_collected)?;
        d.set_item("delivered", m.delivered)?;
        d.set_item("cells_visited", m.cells_visited)?;
        d.set_item("primary", m.primary)?;
        Ok(d)
    }
}

impl NativeRobobo {
    fn no_base(&self) -> PyErr {
        PyAttributeError::new_err(format!(
            "Scene does not have a base (task {} has no target area)",
            self.env.task().name
        ))
    }
}

/// The IR layout ``NativeRobobo`` uses: 16 rays per sensor, summed with the course's formula.
///
/// Returns:
///     dict: ``columns`` and ``rows`` (int: the ray grid, 4 x 4), ``azimuth_rad`` and ``elevation_rad``
///     (tuple[float, float]: the first and last column's and row's angle, rad, + = left and + = up),
///     ``height`` (a list of floats: each sensor's height above the floor, m) and ``pitch_rad``
///     (a list of floats: each sensor's downward pitch, rad, + = down), both in the course's sensor
///     order (``ir_sensor_poses``), ``range`` (float: m), and the formula's ``gain``, ``exponent``
///     and ``min_distance`` (float; a reading is ``sum(gain * max(d, min_distance) ** exponent)``
///     over the rays that meet something within ``range``).
#[pyfunction]
pub fn course_ir_layout(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
    let grid = GAZEBO_IR_GRID;
    let d = PyDict::new(py);
    d.set_item("columns", grid.columns)?;
    d.set_item("azimuth_rad", grid.azimuth_rad)?;
    d.set_item("rows", grid.rows)?;
    d.set_item("elevation_rad", grid.elevation_rad)?;
    d.set_item("height", grid.height.to_vec())?;
    d.set_item("pitch_rad", grid.pitch_rad.to_vec())?;
    d.set_item("range", COURSE_IR.range)?;
    d.set_item("gain", robobo_sim::robobo::IR_GAIN)?;
    d.set_item("exponent", robobo_sim::robobo::IR_EXPONENT)?;
    d.set_item("min_distance", robobo_sim::robobo::IR_MIN_DISTANCE)?;
    Ok(d)
}

/// The 8 IR sensors' poses, in the course's order (that of ``read_irs``).
///
/// Returns:
///     list[tuple[str, float, float, float]]: ``(name, x, y, heading_deg)`` relative to the axle
///     midpoint: x forward and y left in m, the heading in degrees (+ = left).
#[pyfunction]
pub fn ir_sensor_poses() -> Vec<(&'static str, f64, f64, f64)> {
    IR_SENSORS
        .iter()
        .map(|s| (s.name, s.x, s.y, s.heading_deg))
        .collect()
}
