//! `robobo-lab bench sim`: per task, agent steps per second on one core and the real-time factor
//! (simulated seconds per wall second), camera and IR on, random actions, and the camera's render alone
//! per frame; medians of several runs.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use robobo_sim::{Env, Task};

use super::{Figure, median_of, median_result, seconds};
use crate::Result;

/// Agent steps per timed run.
const STEPS: u64 = 20_000;

/// Measures the sim figures, each the median of `runs` runs.
pub fn run(runs: usize) -> Result<Vec<Figure>> {
    let dir = tasks_dir();
    let mut figures = Vec::new();
    for name in ["avoid", "collect", "push_home"] {
        let task = Task::from_path(dir.join(format!("{name}.ron")))?;
        let mut env = Env::new(&task)?;
        // Warm up (allocations, caches), then time.
        drive(&mut env, 2_000, 99)?;
        let mut run_index = 0;
        let mut failure = None;
        let per_step = median_of(runs, || {
            run_index += 1;
            let mut result = Ok(0);
            let s = seconds(|| result = drive(&mut env, STEPS, run_index));
            if let Err(e) = result {
                failure = Some(e);
            }
            s / STEPS as f64
        });
        if let Some(e) = failure {
            return Err(e.into());
        }
        let resets = median_of(runs, || {
            let n = 500;
            seconds(|| {
                for seed in 0..n {
                    env.reset(seed);
                }
            }) / n as f64
        });
        figures.push(Figure::new(
            format!("{name} agent_steps_per_s"),
            1.0 / per_step,
            "steps/s",
        ));
        figures.push(Figure::new(
            format!("{name} real_time_factor"),
            task.physics.action_duration / per_step,
            "sim_s/wall_s",
        ));
        figures.push(Figure::new(format!("{name} step"), per_step * 1e6, "us/step"));
        figures.push(Figure::new(format!("{name} reset"), resets * 1e6, "us/reset"));
        let mut run_index = 0;
        let per_frame = median_result(runs, || {
            run_index += 1;
            Ok(camera_seconds(&mut env, run_index)?)
        })?;
        figures.push(Figure::new(
            format!("{name} camera_render"),
            per_frame * 1e6,
            "us/frame",
        ));
    }
    Ok(figures)
}

/// Camera frames timed per run: each from a new pose, so the figure covers what the robot sees.
const FRAMES: u64 = 2_000;

/// Seconds per camera frame (the render alone, which every step of a task with colour to see also does;
/// avoid's steps skip it, `Task::camera_sees_no_colour`), over [`FRAMES`] poses of a random drive.
fn camera_seconds(env: &mut Env, seed: u64) -> Result<f64, robobo_sim::SimError> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed.wrapping_add(1 << 32));
    env.reset(seed);
    let mut total = 0.0;
    let mut frames = 0;
    for _ in 0..FRAMES {
        let action = rng.random_range(0..env.num_actions());
        if env.step(action)?.done() {
            env.reset(seed.wrapping_add(frames + 1));
        }
        // Four renders of the same pose per timer read keep the clock's own cost out of the figure.
        total += seconds(|| {
            for _ in 0..4 {
                env.render_camera_now();
            }
        });
        frames += 4;
    }
    Ok(total / frames as f64)
}

/// `steps` random actions, resetting finished episodes; returns the episodes finished.
fn drive(env: &mut Env, steps: u64, seed: u64) -> Result<u64, robobo_sim::SimError> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut episodes = 0;
    env.reset(seed);
    for _ in 0..steps {
        let action = rng.random_range(0..env.num_actions());
        if env.step(action)?.done() {
            episodes += 1;
            env.reset(seed.wrapping_mul(1000).wrapping_add(episodes));
        }
    }
    Ok(episodes)
}

/// `scenarios/tasks` under the working directory if there is one, else the repository's.
fn tasks_dir() -> std::path::PathBuf {
    let local = std::path::PathBuf::from("scenarios/tasks");
    if local.is_dir() {
        local
    } else {
        std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/tasks")
    }
}
