//! The Gymnasium-style environment: `reset(seed)`, `step(action)`, observation, signals, metrics.

use std::borrow::Cow;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::coverage::Coverage;
use crate::error::{ErrorKind, SimError};
use crate::geometry::{Vec2, wrap_angle};
use crate::kind::StepFacts;
use crate::metrics::{EpisodeMetrics, zero_metrics};
use crate::randomize::{Deviations, IrDeviation};
use crate::robot;
use crate::sensors::{CameraFeatures, CameraImage, IrRays, SceneItem, gather_scene, ir_readings};
use crate::signals::{NUM_SIGNALS, SIGNAL_NAMES, idx};
use crate::task::{IrNoise, Layout, ObservationPart, Task};
use crate::world::{BlockContact, World, draw_layout};

/// What one [`Env::step`] reports; the observation and signals are read from the env.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StepResult {
    /// The task's own end: all food collected (collect), the block delivered (push_home), the block
    /// touched or a wall or obstacle hit (touch_any, touch_front). Avoid never terminates.
    pub terminated: bool,
    /// The time limit was reached without the task ending (bootstrap from the next state).
    pub truncated: bool,
}

impl StepResult {
    /// Whether the episode is over either way.
    pub fn done(self) -> bool {
        self.terminated || self.truncated
    }
}

#[derive(Debug, Clone, Copy)]
struct Drive {
    left: f64,
    right: f64,
    forward: f32,
    turn: f32,
}

impl Drive {
    /// Wheel commands with the unicycle velocities the physics imposes.
    fn new(left: f64, right: f64) -> Drive {
        let (forward, turn) = robot::wheel_kinematics(left, right);
        Drive {
            left,
            right,
            forward: forward as f32,
            turn: turn as f32,
        }
    }
}

/// One simulated Robobo in one task.
pub struct Env {
    task: Task,
    drives: Vec<Drive>,
    world: World,
    scene: Vec<SceneItem>,
    camera: CameraImage,
    features: CameraFeatures,
    ir: [f64; 8],
    /// The IR rays' directions, from the task's `ir` (worked out once).
    ir_rays: IrRays,
    observation: Vec<f32>,
    signals: [f64; NUM_SIGNALS],
    noise: ChaCha8Rng,
    done: bool,
    last_action: Option<usize>,
    /// The wheel commands held now (the last action's or [`Env::drive`]'s; 0 after a reset).
    wheels: (f64, f64),
    /// Each wheel's rotation since the reset (rad; left, right), from the commanded rim speeds.
    wheel_angles: (f64, f64),
    /// Physics steps since the reset.
    physics_steps: u64,
    /// Whether sensing leaves the camera to [`Env::render_camera_now`] ([`Env::set_camera_on_demand`]).
    camera_on_demand: bool,
    /// Whether the camera's features are zero whatever it sees: nothing green or red in the task and no
    /// pixel observation ([`Task::camera_sees_no_colour`]). Sensing then skips the render, which would
    /// only give the zero features it keeps; [`Env::camera_image`] renders when asked.
    camera_colourless: bool,
    metrics: EpisodeMetrics,
    /// The cells visited this episode (see [`EpisodeMetrics::cells_visited`]).
    coverage: Coverage,
    diagonal: f64,
    /// The task's success so far (a touch task: whether the goal contact happened).
    success: bool,
    /// This episode's robot and world, drawn from the task's `randomize` (`None` without one).
    deviations: Option<Deviations>,
    /// The per-step part of the IR randomization (with `deviations`).
    ir_deviation: Option<IrDeviation>,
    /// With latency: the wheel commands waiting to drive, oldest first.
    pending: std::collections::VecDeque<(f64, f64)>,
}

impl Env {
    /// An environment for `task`, already reset with seed 0.
    ///
    /// # Errors
    /// The task breaks one of a task file's rules ([`Task::validate`]): a task built or changed in code
    /// is checked as strictly as one loaded from a file.
    pub fn new(task: &Task) -> Result<Env, SimError> {
        task.validate()?;
        let drives = task.actions.iter().map(|a| Drive::new(a.left, a.right)).collect();
        let mut layout_rng = ChaCha8Rng::seed_from_u64(0);
        let mut episode_rng = ChaCha8Rng::seed_from_u64(0);
        let world = World::build(task, draw_layout(task, &mut layout_rng, &mut episode_rng));
        let mut env = Env {
            task: task.clone(),
            drives,
            world,
            scene: Vec::new(),
            camera: CameraImage::new(&task.camera),
            features: CameraFeatures::default(),
            ir: [0.0; 8],
            ir_rays: IrRays::new(&task.ir),
            observation: vec![0.0; task.observation_len()],
            signals: [0.0; NUM_SIGNALS],
            noise: ChaCha8Rng::seed_from_u64(0),
            done: false,
            last_action: None,
            wheels: (0.0, 0.0),
            wheel_angles: (0.0, 0.0),
            physics_steps: 0,
            camera_on_demand: false,
            camera_colourless: task.camera_sees_no_colour(),
            metrics: zero_metrics(),
            coverage: Coverage::new(task.arena_size),
            diagonal: task.arena_size * std::f64::consts::SQRT_2,
            success: false,
            deviations: None,
            ir_deviation: None,
            pending: std::collections::VecDeque::new(),
        };
        env.reset(0);
        Ok(env)
    }

    /// Starts a new episode from `seed` and returns its first observation. The same seed gives the
    /// same layout, start and noise, bit for bit.
    pub fn reset(&mut self, seed: u64) -> &[f32] {
        // Three independent streams: layout (unless the task fixes it), start heading, IR noise.
        let mut layout_rng = match self.task.layout {
            Layout::PerEpisode => ChaCha8Rng::seed_from_u64(seed),
            Layout::Fixed(s) => ChaCha8Rng::seed_from_u64(s),
        };
        let mut episode_rng = ChaCha8Rng::seed_from_u64(seed);
        episode_rng.set_stream(1);
        self.noise = ChaCha8Rng::seed_from_u64(seed);
        self.noise.set_stream(2);
        // Randomization draws from streams of its own (3 and 4), so the layout and start are the
        // nominal task's for the same seed.
        self.deviations = self.task.randomize.as_ref().map(|r| r.draw(seed));
        self.ir_deviation = self.task.randomize.as_ref().map(|_| IrDeviation::new(seed));
        self.pending.clear();
        let layout = draw_layout(&self.task, &mut layout_rng, &mut episode_rng);
        self.world = match (&self.deviations, &self.task.block) {
            (Some(d), Some(block)) if d.friction != 1.0 || d.mass != 1.0 => {
                let mut task = self.task.clone();
                task.block = Some(crate::BlockSpec {
                    friction: block.friction * d.friction,
                    mass: block.mass * d.mass,
                    ..*block
                });
                World::build(&task, layout)
            }
            _ => World::build(&self.task, layout),
        };
        self.done = false;
        self.last_action = None;
        self.wheels = (0.0, 0.0);
        self.wheel_angles = (0.0, 0.0);
        self.physics_steps = 0;
        self.metrics = zero_metrics();
        self.metrics.delivered = self.world.delivered();
        self.success = false;
        self.coverage.clear();
        let (x, y, _) = self.robot_pose();
        self.coverage.visit(x, y);
        self.metrics.cells_visited = self.coverage.visited();
        self.sense();
        if let Some((frames, height, width)) = self.task.pixel_shape() {
            // Every stacked frame starts as the first image.
            let frame = height * width;
            for k in 0..frames.saturating_sub(1) {
                self.observation
                    .copy_within((frames - 1) * frame..frames * frame, k * frame);
            }
        }
        self.update_signals(0.0, 0.0, false, 0);
        self.update_touch_signals(None, false);
        self.update_coverage_signals(0);
        &self.observation
    }

    /// Holds action `action`'s wheel speeds for the task's action duration (the drive loop of
    /// [`Env::drive`] with the action's commands), then applies the time limit.
    pub fn step(&mut self, action: usize) -> Result<StepResult, SimError> {
        let Some(drive) = self.drives.get(action).copied() else {
            return Err(SimError::new(ErrorKind::ActionOutOfRange {
                action,
                num_actions: self.drives.len(),
            }));
        };
        if self.done {
            return Err(SimError::new(ErrorKind::EpisodeOver));
        }
        self.last_action = Some(action);
        let commanded = (drive.left, drive.right);
        let drive = match &self.deviations {
            None => drive,
            Some(d) => {
                // Latency: the command drives once `latency` later ones have been given; until then the
                // wheels keep the command before it (still, at the start of an episode).
                self.pending.push_back(commanded);
                let (left, right) = if self.pending.len() > d.latency as usize {
                    self.pending.pop_front().unwrap_or_default()
                } else {
                    (0.0, 0.0)
                };
                let (left, right) = d.wheels(left, right);
                Drive::new(left, right)
            }
        };
        let terminated = self.hold(
            drive,
            commanded,
            self.task.physics.substeps,
            self.task.physics.action_duration,
        );
        let truncated = !terminated && self.metrics.steps >= self.task.time_limit;
        self.done = terminated || truncated;
        Ok(StepResult {
            terminated,
            truncated,
        })
    }

    /// Holds wheel commands (-100..100) `left`, `right` for `millis` ms of simulated time: the
    /// continuous drive of the course's `move_blocking(left_speed, right_speed, millis)`. The world is
    /// stepped at the task's fixed `physics.dt` through the same physics, sensing and signals as
    /// [`Env::step`]; the duration rounds up to whole physics steps (a 0 ms call changes nothing) and
    /// commands are clamped to -100..100, as the course simulator's wheel script does. Each call counts as
    /// one step in the metrics. Unlike [`Env::step`] it ignores the time limit and the episode's end (the
    /// simulation runs on, as the course's does): `truncated` is always false, `terminated` reports the
    /// task's own end condition on this call.
    ///
    /// # Errors
    /// A command or duration that is not finite, or a negative duration ([`ErrorKind::Argument`]).
    pub fn drive(&mut self, left: f64, right: f64, millis: f64) -> Result<StepResult, SimError> {
        for (name, value) in [("left_speed", left), ("right_speed", right), ("millis", millis)] {
            if !value.is_finite() {
                return Err(SimError::new(ErrorKind::Argument {
                    name,
                    message: format!("must be a finite number (got {value})"),
                }));
            }
        }
        if millis < 0.0 {
            return Err(SimError::new(ErrorKind::Argument {
                name: "millis",
                message: format!("must be at least 0 (got {millis})"),
            }));
        }
        let steps = (millis / 1000.0 / self.task.physics.dt - 1e-9).ceil().max(0.0);
        if steps == 0.0 {
            return Ok(StepResult {
                terminated: false,
                truncated: false,
            });
        }
        let (left, right) = (left.clamp(-100.0, 100.0), right.clamp(-100.0, 100.0));
        // The motors' deviations apply; latency does not (the course's blocking move has none to model).
        let drive = match &self.deviations {
            Some(d) => {
                let (l, r) = d.wheels(left, right);
                Drive::new(l, r)
            }
            None => Drive::new(left, right),
        };
        self.last_action = None;
        // At most 2^32 physics steps (over six years at 0.05 s) per call.
        let substeps = steps.min(f64::from(u32::MAX)) as u32;
        // The motion's duration, for the speed signal: the requested one when it is a whole number of
        // physics steps (so that drive(l, r, 300) is bit for bit the 0.3 s action), else the steps'.
        let stepped = f64::from(substeps) * self.task.physics.dt;
        let duration = if (stepped - millis / 1000.0).abs() < 1e-9 {
            millis / 1000.0
        } else {
            stepped
        };
        let terminated = self.hold(drive, (left, right), substeps, duration);
        Ok(StepResult {
            terminated,
            truncated: false,
        })
    }

    /// Simulated time since the reset (s): physics steps times the task's `physics.dt`.
    pub fn sim_time(&self) -> f64 {
        self.physics_steps as f64 * self.task.physics.dt
    }

    /// The wheel commands held now (left, right; -100..100): the last action's or [`Env::drive`]'s.
    pub fn wheel_commands(&self) -> (f64, f64) {
        self.wheels
    }

    /// Each wheel's rotation since the reset (rad; left, right), integrated from the commanded rim
    /// speeds at every physics step.
    pub fn wheel_angles(&self) -> (f64, f64) {
        self.wheel_angles
    }

    /// The robot's axle midpoint (m; x, y, arena centre at 0) and heading (rad, 0 = +x, + = left).
    pub fn robot_pose(&self) -> (f64, f64, f64) {
        let (p, heading) = self.world.robot_pose();
        (f64::from(p.x), f64::from(p.y), wrap_angle(f64::from(heading)))
    }

    /// The IR sensors' current readings in Robobo's order (BackL, BackR, FrontL, FrontR, FrontC, FrontRR,
    /// BackC, FrontLL), as the signals `ir_*` hold them.
    pub fn ir(&self) -> [f64; 8] {
        self.ir
    }

    /// The block's centre (m) if the task has one.
    pub fn block_position(&self) -> Option<(f64, f64)> {
        self.world
            .block_pose()
            .map(|(c, _)| (f64::from(c.x), f64::from(c.y)))
    }

    /// The target area's centre (m) if the task has one.
    pub fn target_position(&self) -> Option<(f64, f64)> {
        self.world
            .target
            .map(|t| (f64::from(t.centre.x), f64::from(t.centre.y)))
    }

    /// Puts the robot's axle midpoint at (`x`, `y`) with `heading` (rad), at rest, and senses again (the
    /// course simulator's `set_position`). Like CoppeliaSim's it teleports: nothing checks that the
    /// body is clear of walls and obstacles.
    ///
    /// # Errors
    /// A value that is not finite, or a point outside the arena ([`ErrorKind::Argument`]).
    pub fn set_robot_pose(&mut self, x: f64, y: f64, heading: f64) -> Result<(), SimError> {
        let half = f64::from(self.world.half_arena);
        for (name, value) in [("x", x), ("y", y)] {
            if !value.is_finite() || value.abs() >= half {
                return Err(SimError::new(ErrorKind::Argument {
                    name,
                    message: format!("must lie inside the arena, -{half}..{half} m (got {value})"),
                }));
            }
        }
        if !heading.is_finite() {
            return Err(SimError::new(ErrorKind::Argument {
                name: "heading",
                message: format!("must be a finite angle in radians (got {heading})"),
            }));
        }
        self.world
            .set_robot_pose(Vec2::new(x as f32, y as f32), wrap_angle(heading) as f32);
        self.sense();
        self.update_signals(0.0, 0.0, false, 0);
        Ok(())
    }

    /// Points the camera: `pan_deg` (+ = left) and `tilt_deg` (- = down) relative to the robot, and
    /// renders again (the course's phone pan and tilt). Pixel observations gain this frame.
    ///
    /// # Errors
    /// An angle that is not finite or beyond +-180 deg (pan) or +-90 deg (tilt) ([`ErrorKind::Argument`]).
    pub fn set_camera_pan_tilt(&mut self, pan_deg: f64, tilt_deg: f64) -> Result<(), SimError> {
        for (name, value, limit) in [("pan_deg", pan_deg, 180.0), ("tilt_deg", tilt_deg, 90.0)] {
            if !value.is_finite() || value.abs() > limit {
                return Err(SimError::new(ErrorKind::Argument {
                    name,
                    message: format!("must lie in -{limit}..{limit} deg (got {value})"),
                }));
            }
        }
        self.task.camera.pan_deg = pan_deg;
        self.task.camera.tilt_deg = tilt_deg;
        self.camera = CameraImage::new(&self.task.camera);
        self.sense();
        self.update_signals(0.0, 0.0, false, 0);
        Ok(())
    }

    /// With `on`, sensing does not render the camera: the camera image, its features (and so the
    /// `green_*`/`red_*` signals and camera observation parts) keep the last frame until
    /// [`Env::render_camera_now`]. For a caller that looks at the camera only now and then (robobo-py's
    /// `SimulationRobobo`, whose `read_image_front` renders); off by default, and the tasks never use it.
    pub fn set_camera_on_demand(&mut self, on: bool) {
        self.camera_on_demand = on;
        if !on {
            self.render_camera_now();
        }
    }

    /// Renders the camera from the robot's current pose (what every sensing does unless
    /// [`Env::set_camera_on_demand`]).
    pub fn render_camera_now(&mut self) {
        self.features = render_camera_into(&mut self.camera, &self.scene, &self.world, &self.task);
        if let Some(d) = self.deviations.as_ref().filter(|d| d.changes_colours()) {
            // This episode's camera shows other colours: its features are counted from what it shows,
            // with the deployable observation's colour classes.
            let bgr = camera_bgr(&self.camera, Some(d));
            let image = crate::interface::BgrImage {
                bytes: &bgr,
                height: self.camera.height(),
                width: self.camera.width(),
            };
            let grid = (self.camera.width(), self.camera.height());
            if let Ok(features) =
                crate::interface::camera_features(image, grid, &crate::interface::ColourClasses::default())
            {
                self.features = features;
            }
        }
    }

    /// The camera's current frame as `IRobobo.read_image_front()` gives it (BGR, `height x width x 3`),
    /// in this episode's colours when the task randomizes them.
    pub fn camera_bgr(&self) -> Vec<u8> {
        camera_bgr(&self.camera_image(), self.deviations.as_ref())
    }

    /// This episode's robot and world, drawn from the task's `randomize`; `None` without one.
    pub fn deviations(&self) -> Option<&Deviations> {
        self.deviations.as_ref()
    }

    /// Holds `drive` for `substeps` physics steps lasting `duration` (s) in all, then senses and updates
    /// the metrics and signals; returns whether the task's own end condition holds. The one drive loop of
    /// [`Env::step`] and [`Env::drive`].
    fn hold(&mut self, drive: Drive, commanded: (f64, f64), substeps: u32, duration: f64) -> bool {
        let (start, start_heading) = self.world.robot_pose();
        let mut previous = start;
        let mut path = 0.0f64;
        let mut collided = false;
        let mut food_collected = 0;
        let has_food = !self.world.food.is_empty();
        let has_block = self.world.block_pose().is_some();
        // The first contact with the block in this step, and whether a wall was touched (read by
        // geometry after each physics step; neither changes the physics).
        let mut contact = None;
        let mut wall_hit = false;
        let dt = self.task.physics.dt as f32;
        self.wheels = commanded;
        // The encoders turn with the commanded rim speeds (a blocked robot's wheels slip, as a motor
        // holding its target velocity would).
        let rim =
            |command: f64| command / 100.0 * robot::MAX_SPEED * self.task.physics.dt / robot::WHEEL_RADIUS;
        let (turn_left, turn_right) = (rim(drive.left), rim(drive.right));
        let mut new_cells = 0;
        for _ in 0..substeps {
            let touching = self.world.substep(drive.forward, drive.turn, dt);
            collided |= touching;
            self.physics_steps += 1;
            self.wheel_angles.0 += turn_left;
            self.wheel_angles.1 += turn_right;
            if collided && !wall_hit {
                wall_hit = self.world.robot_touches_wall();
            }
            if has_block && contact.is_none() {
                contact = self.world.block_contact();
            }
            let (p, _) = self.world.robot_pose();
            path += f64::from(p.sub(previous).length());
            previous = p;
            if !touching && self.coverage.visit(f64::from(p.x), f64::from(p.y)) {
                new_cells += 1;
            }
            if has_food {
                food_collected += self.world.collect_food();
            }
        }
        let (end, end_heading) = self.world.robot_pose();
        let moved = end.sub(start);
        let mean_heading = Vec2::from_angle(start_heading).add(Vec2::from_angle(end_heading));
        let along = if mean_heading.length() > 1e-6 {
            moved.dot(mean_heading.scale(1.0 / mean_heading.length()))
        } else {
            0.0
        };
        let speed = f64::from(along) / duration;

        let m = &mut self.metrics;
        m.steps += 1;
        m.distance_travelled += path;
        if collided {
            m.collisions += 1;
        } else {
            m.distance_without_collision += path;
        }
        m.food_collected += food_collected;
        m.cells_visited = self.coverage.visited();
        m.delivered = self.world.delivered();
        if m.delivered && m.steps_to_deliver.is_none() {
            m.steps_to_deliver = Some(m.steps);
        }
        self.sense();
        self.update_signals(speed, f64::from(moved.length()), collided, food_collected);
        self.update_touch_signals(contact, wall_hit);
        self.update_coverage_signals(new_cells);

        let facts = StepFacts {
            contact,
            collided,
            // Derived from the signal just written (food left in the arena), not counted again.
            all_food_collected: self.signals[idx::FOOD_REMAINING] == 0.0,
            delivered: self.metrics.delivered,
        };
        self.task.kind.rules().step(&facts, &mut self.success)
    }

    /// The current observation (after the last step or reset), normalised as the task declares.
    pub fn observation(&self) -> &[f32] {
        &self.observation
    }

    /// The observation's length.
    pub fn observation_len(&self) -> usize {
        self.observation.len()
    }

    /// Per observation value, the closed interval it always lies in.
    pub fn observation_bounds(&self) -> Vec<(f32, f32)> {
        // A randomized robot's readings (gains, offsets, noise, another curve) have no finite bound.
        let ir_max = if self.task.randomize.is_some() {
            f64::INFINITY
        } else {
            f64::from(self.task.ir.rays_per_sensor()) * robot::ir_intensity(0.0)
        };
        let mut bounds = Vec::with_capacity(self.observation.len());
        for part in &self.task.observation {
            match *part {
                ObservationPart::Ir(n) => bounds.extend([(0.0, n.apply(ir_max)); 8]),
                ObservationPart::Wheels(n) => bounds.extend([(n.apply(-100.0).min(0.0), n.apply(100.0)); 2]),
                ObservationPart::GreenThirds(n) | ObservationPart::RedThirds(n) => {
                    bounds.extend([(0.0, n.apply(100.0)); 3])
                }
                ObservationPart::RedBottom => bounds.push((0.0, 1.0)),
                ObservationPart::Pixels { .. } => bounds.resize(self.observation.len(), (0.0, 1.0)),
            }
        }
        bounds
    }

    /// The number of actions.
    pub fn num_actions(&self) -> usize {
        self.drives.len()
    }

    /// The action names, in index order.
    pub fn action_names(&self) -> Vec<&str> {
        self.task.action_names()
    }

    /// The signal names, the same for every task, in the order of [`Env::signals`].
    pub fn signal_names(&self) -> &'static [&'static str] {
        &SIGNAL_NAMES
    }

    /// The signal values after the last step or reset (see [`crate::SIGNAL_NAMES`] for units).
    pub fn signals(&self) -> &[f64] {
        &self.signals
    }

    /// The current episode's task metrics.
    pub fn episode_metrics(&self) -> EpisodeMetrics {
        let mut m = self.metrics;
        let rules = self.task.kind.rules();
        m.primary = rules.primary(&m, self.success);
        m.secondary = rules.secondary(&m);
        m
    }

    /// The task.
    pub fn task(&self) -> &Task {
        &self.task
    }

    /// The camera's current frame: the last render (with [`Env::set_camera_on_demand`], the last
    /// [`Env::render_camera_now`]), or, in a task whose camera can see no colour (whose sensing skips the
    /// render, [`Task::camera_sees_no_colour`]), a frame rendered now from the robot's pose.
    pub fn camera_image(&self) -> Cow<'_, CameraImage> {
        if self.camera_colourless && !self.camera_on_demand {
            let mut frame = self.camera.clone();
            render_camera_into(&mut frame, &self.scene, &self.world, &self.task);
            Cow::Owned(frame)
        } else {
            Cow::Borrowed(&self.camera)
        }
    }

    /// The camera's current colour features.
    pub fn camera_features(&self) -> CameraFeatures {
        self.features
    }

    /// Whether the episode has ended (a step now is an error until the next reset).
    pub fn is_done(&self) -> bool {
        self.done
    }

    pub(crate) fn world(&self) -> &World {
        &self.world
    }

    pub(crate) fn scene(&self) -> &[SceneItem] {
        &self.scene
    }

    fn sense(&mut self) {
        gather_scene(&self.world, &mut self.scene);
        let pose = self.world.robot_pose();
        ir_readings(
            &self.ir_rays,
            self.task.ir.range,
            &self.scene,
            (self.world.half_arena, self.task.wall_height as f32),
            pose,
            &mut self.ir,
        );
        if let IrNoise::Multiplicative { std } = self.task.ir.noise {
            // A sensor saturates where a touching, noise-free one reads: all its rays at 1 cm.
            let saturation = f64::from(self.task.ir.rays_per_sensor()) * robot::ir_intensity(0.0);
            for value in &mut self.ir {
                let u1: f64 = 1.0 - self.noise.random::<f64>();
                let u2: f64 = self.noise.random::<f64>();
                let gauss = (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos();
                *value = (*value * (1.0 + std * gauss).max(0.0)).min(saturation);
            }
        }
        if let (Some(spec), Some(d), Some(ir)) =
            (&self.task.randomize, &self.deviations, &mut self.ir_deviation)
        {
            ir.apply(spec, d, &mut self.ir);
        }
        if !self.camera_on_demand && !self.camera_colourless {
            self.render_camera_now();
        }

        let (left, right) = self.wheels;
        let mut i = 0;
        for part in &self.task.observation {
            match *part {
                ObservationPart::Ir(n) => {
                    for &v in &self.ir {
                        self.observation[i] = n.apply(v);
                        i += 1;
                    }
                }
                ObservationPart::Wheels(n) => {
                    self.observation[i] = n.apply(left);
                    self.observation[i + 1] = n.apply(right);
                    i += 2;
                }
                ObservationPart::GreenThirds(n) => {
                    for &g in &self.features.green {
                        self.observation[i] = n.apply(g);
                        i += 1;
                    }
                }
                ObservationPart::RedBottom => {
                    self.observation[i] = f32::from(u8::from(self.features.red_bottom));
                    i += 1;
                }
                ObservationPart::RedThirds(n) => {
                    for &r in &self.features.red {
                        self.observation[i] = n.apply(r);
                        i += 1;
                    }
                }
                ObservationPart::Pixels { frames } => {
                    // Drop the oldest frame, append this step's image in grayscale.
                    let (w, h) = (self.camera.width(), self.camera.height());
                    let frame = w * h;
                    let last = (frames as usize - 1) * frame;
                    self.observation.copy_within(frame..frame + last, 0);
                    for r in 0..h {
                        for c in 0..w {
                            let [red, green, blue] = self.camera.rgb(c, r);
                            self.observation[last + r * w + c] = luma(red, green, blue);
                        }
                    }
                    i += frame * frames as usize;
                }
            }
        }
    }

    fn update_signals(&mut self, speed: f64, displacement: f64, collided: bool, food: u32) {
        let (p, heading) = self.world.robot_pose();
        let (px, py) = (f64::from(p.x), f64::from(p.y));
        let heading = wrap_angle(f64::from(heading));
        let polar = |x: f64, y: f64| {
            let (dx, dy) = (x - px, y - py);
            ((dx * dx + dy * dy).sqrt(), wrap_angle(dy.atan2(dx) - heading))
        };
        let s = &mut self.signals;
        s[idx::IR..idx::IR + 8].copy_from_slice(&self.ir);
        let (left, right) = self.wheels;
        s[idx::WHEEL_LEFT] = left;
        s[idx::WHEEL_RIGHT] = right;
        s[idx::ACTION] = self.last_action.map_or(-1.0, |a| a as f64);
        s[idx::GREEN..idx::GREEN + 3].copy_from_slice(&self.features.green);
        s[idx::RED..idx::RED + 3].copy_from_slice(&self.features.red);
        s[idx::RED_BOTTOM] = f64::from(u8::from(self.features.red_bottom));
        s[idx::GREEN_BOTTOM] = self.features.green_bottom;
        s[idx::X] = px;
        s[idx::Y] = py;
        s[idx::HEADING] = heading;
        s[idx::SPEED] = speed;
        s[idx::DISPLACEMENT] = displacement;
        s[idx::DISTANCE_TRAVELLED] = self.metrics.distance_travelled;
        s[idx::COLLIDED] = f64::from(u8::from(collided));
        s[idx::COLLISIONS] = f64::from(self.metrics.collisions);

        let nearest = self
            .world
            .food
            .iter()
            .filter(|f| f.alive)
            .map(|f| polar(f64::from(f.solid.obb.centre.x), f64::from(f.solid.obb.centre.y)))
            .min_by(|a, b| a.0.total_cmp(&b.0));
        let (fd, fb) = nearest.unwrap_or((self.diagonal, 0.0));
        s[idx::FOOD_DISTANCE] = fd;
        s[idx::FOOD_BEARING] = fb;
        s[idx::FOOD_COLLECTED] = f64::from(food);
        s[idx::FOOD_TOTAL] = f64::from(self.metrics.food_collected);
        s[idx::FOOD_REMAINING] = self.world.food.iter().filter(|f| f.alive).count() as f64;

        let block = self
            .world
            .block_pose()
            .map(|(c, _)| (f64::from(c.x), f64::from(c.y)));
        let target = self
            .world
            .target
            .map(|t| (f64::from(t.centre.x), f64::from(t.centre.y)));
        let (bd, bb) = block.map_or((self.diagonal, 0.0), |(x, y)| polar(x, y));
        s[idx::BLOCK_DISTANCE] = bd;
        s[idx::BLOCK_BEARING] = bb;
        s[idx::BLOCK_IN_PUSHER] = f64::from(u8::from(self.world.block_in_pusher()));
        s[idx::BLOCK_TARGET_DISTANCE] = match (block, target) {
            (Some((bx, by)), Some((tx, ty))) => ((bx - tx).powi(2) + (by - ty).powi(2)).sqrt(),
            _ => self.diagonal,
        };
        let (td, tb) = target.map_or((self.diagonal, 0.0), |(x, y)| polar(x, y));
        s[idx::TARGET_DISTANCE] = td;
        s[idx::TARGET_BEARING] = tb;
        s[idx::DELIVERED] = f64::from(u8::from(self.metrics.delivered));
        s[idx::STEP] = f64::from(self.metrics.steps);
    }
}

impl Env {
    fn update_touch_signals(&mut self, contact: Option<BlockContact>, wall_hit: bool) {
        let s = &mut self.signals;
        s[idx::CONTACT] = f64::from(u8::from(contact.is_some()));
        s[idx::CONTACT_FRONT] = f64::from(u8::from(contact == Some(BlockContact::Front)));
        s[idx::CONTACT_OTHER] = f64::from(u8::from(contact == Some(BlockContact::Other)));
        s[idx::WALL_HIT] = f64::from(u8::from(wall_hit));
    }

    fn update_coverage_signals(&mut self, new_cells: u32) {
        self.signals[idx::CELLS_VISITED] = f64::from(self.coverage.visited());
        self.signals[idx::NEW_CELLS] = f64::from(new_cells);
    }

    /// The coverage grid of this episode: which 10 cm cells the robot's axle midpoint has visited
    /// without contact ([`EpisodeMetrics::cells_visited`]).
    pub fn coverage(&self) -> &Coverage {
        &self.coverage
    }
}

/// Grayscale of one pixel in 0..1 (ITU-R BT.601 luma).
fn luma(red: u8, green: u8, blue: u8) -> f32 {
    (0.299 * f32::from(red) + 0.587 * f32::from(green) + 0.114 * f32::from(blue)) / 255.0
}

/// Renders `frame` from the robot's pose in `world` with `task`'s camera mount and returns its colour
/// features.
/// `frame` in BGR, each pixel's colour changed by `deviations`.
fn camera_bgr(frame: &CameraImage, deviations: Option<&Deviations>) -> Vec<u8> {
    let mut bgr = frame.to_bgr();
    if let Some(d) = deviations.filter(|d| d.changes_colours()) {
        for pixel in bgr.chunks_exact_mut(3) {
            let [r, g, b] = d.colour([pixel[2], pixel[1], pixel[0]]);
            pixel.copy_from_slice(&[b, g, r]);
        }
    }
    bgr
}

fn render_camera_into(
    frame: &mut CameraImage,
    scene: &[SceneItem],
    world: &World,
    task: &Task,
) -> CameraFeatures {
    frame.render(
        scene,
        world,
        world.robot_pose(),
        task.camera.mount_height as f32,
        task.wall_height as f32,
    )
}
