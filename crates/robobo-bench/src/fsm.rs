//! `robobo-lab bench fsm`: the reward machine's cost per environment step.
//!
//! The machines read a realistic signal table: the simulator's own names (`robobo_sim::SIGNAL_NAMES`, about
//! 40 signals, of which the machines read 12 to 14), with values from a scripted, seeded trajectory that
//! walks the machine through all of its phases, fallbacks and terminal conditions. Episode resets are part
//! of the timed loop (they happen every few dozen steps, as in training).

use std::hint::black_box;
use std::path::Path;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use reward_fsm::{BoundMachine, Counterfactual, Machine};

use super::{Figure, median, median_of, seconds};
use crate::Result;

/// Seed 002's four-phase machine, the crate's test copy.
const SEED002: &str = include_str!("../../../crates/reward-fsm/tests/machines/seed002.ron");
/// Reference-format machines (the crate's test copies): the office world's task 3, and the water world's
/// task 7, the longest file of the three worlds (81 lines).
const OFFICE_T3: &str = include_str!("../../../crates/reward-fsm/tests/reference/office/t3.txt");
const WATER_T7: &str = include_str!("../../../crates/reward-fsm/tests/reference/water/t7.txt");

/// Steps in the pregenerated trajectory (cycled through).
const TRAJECTORY: usize = 4096;
/// Steps per timed run.
const STEPS: usize = 2_000_000;

/// Measures the fsm figures, each the median of `runs` runs.
pub fn run(runs: usize) -> Result<Vec<Figure>> {
    let names = robobo_sim::SIGNAL_NAMES;
    let trajectory = trajectory(&names, 2);
    let mut figures = Vec::new();

    let seed002 = Machine::from_ron_str(SEED002, "seed002.ron")?;
    let load_us = median_of(runs, || {
        let reps = 200;
        1e6 * seconds(|| {
            for _ in 0..reps {
                black_box(Machine::from_ron_str(black_box(SEED002), "seed002.ron").ok());
            }
        }) / f64::from(reps)
    });
    figures.push(Figure::new("fsm seed002_load", load_us, "us"));
    for (name, text) in [("office_t3", OFFICE_T3), ("water_t7", WATER_T7)] {
        let origin = format!("{name}.txt");
        let options = reward_fsm::ImportOptions::default();
        Machine::from_reference_str(text, &origin, &options)?;
        let import_us = median_of(runs, || {
            let reps = 200;
            1e6 * seconds(|| {
                for _ in 0..reps {
                    black_box(Machine::from_reference_str(black_box(text), &origin, &options).ok());
                }
            }) / f64::from(reps)
        });
        figures.push(Figure::new(format!("fsm {name}_import"), import_us, "us"));
    }

    let mut push = |name: &str, unit: &str, (cpu, wall): (f64, f64)| {
        figures.push(Figure::new(format!("fsm {name}"), cpu, unit));
        figures.push(Figure::new(format!("fsm {name}_wall"), wall, unit));
    };
    let mut bound = seed002.bind(&names, 0.99)?;
    let step = ns_per_step(runs, &mut bound, &trajectory, false)?;
    let with_counterfactuals = ns_per_step(runs, &mut bound, &trajectory, true)?;
    push("seed002_step", "ns/step", step);
    push(
        "seed002_step_and_counterfactuals",
        "ns/step",
        with_counterfactuals,
    );
    // The counterfactual evaluation alone, per phase evaluated (the difference of the two medians).
    let phases = bound.num_phases() as f64;
    push(
        "seed002_counterfactual_per_phase",
        "ns/phase",
        (
            (with_counterfactuals.0 - step.0) / phases,
            (with_counterfactuals.1 - step.1) / phases,
        ),
    );

    let shipped = Path::new("scenarios/rewards/state_machine.ron");
    if shipped.exists() {
        let machine = Machine::from_path(shipped)?;
        let mut bound = machine.bind(&names, 0.99)?;
        push(
            "state_machine_step",
            "ns/step",
            ns_per_step(runs, &mut bound, &trajectory, false)?,
        );
    }
    Ok(figures)
}

/// The median over `runs` of the time per step (a step, plus `evaluate_from_every_phase` when asked):
/// (on-CPU ns, wall ns); on-CPU falls back to wall time where the kernel does not report it.
fn ns_per_step(
    runs: usize,
    bound: &mut BoundMachine,
    trajectory: &[Vec<f64>],
    counterfactuals: bool,
) -> Result<(f64, f64)> {
    let mut out = vec![Counterfactual::default(); bound.num_phases()];
    let mut failure = None;
    let mut cpu = Vec::new();
    let wall = median_of(runs, || {
        bound.reset();
        let cpu_before = super::thread_cpu_ns();
        let elapsed = seconds(|| {
            for values in trajectory.iter().cycle().take(STEPS) {
                if counterfactuals && let Err(e) = bound.evaluate_from_every_phase(values, &mut out) {
                    failure = Some(e);
                    return;
                }
                match bound.step(black_box(values)) {
                    Ok(outcome) => {
                        let ended = outcome.termination.is_some();
                        black_box(outcome.reward);
                        if ended {
                            bound.reset();
                        }
                    }
                    Err(e) => {
                        failure = Some(e);
                        return;
                    }
                }
            }
        });
        let wall = 1e9 * elapsed / STEPS as f64;
        cpu.push(match (cpu_before, super::thread_cpu_ns()) {
            (Some(before), Some(after)) => after.saturating_sub(before) as f64 / STEPS as f64,
            _ => wall,
        });
        wall
    });
    match failure {
        Some(e) => Err(e.into()),
        None => Ok((median(&cpu), wall)),
    }
}

/// A seeded trajectory: episodes of 40 to 80 steps that find the red block, push it, see the green target
/// and deliver it (or lose it on the way), with noise on every signal.
fn trajectory(names: &[&str], seed: u64) -> Vec<Vec<f64>> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let index = |name: &str| names.iter().position(|n| *n == name);
    let mut rows = Vec::with_capacity(TRAJECTORY);
    let mut t = 0usize;
    let mut length = 60usize;
    while rows.len() < TRAJECTORY {
        let mut row: Vec<f64> = (0..names.len()).map(|_| rng.random_range(0.0..1.0)).collect();
        let phase_of_episode = t as f64 / length as f64;
        let mut set = |name: &str, value: f64| {
            if let Some(i) = index(name) {
                row[i] = value;
            }
        };
        let noise: f64 = rng.random_range(-3.0..3.0);
        set("red_center", (phase_of_episode * 120.0 + noise).clamp(0.0, 100.0));
        set("red_left", (10.0 + noise).max(0.0));
        set("red_right", (8.0 - noise).max(0.0));
        let holding = phase_of_episode > 0.35 && rng.random_range(0.0..1.0) > 0.05;
        set("red_bottom", f64::from(u8::from(holding)));
        set("block_in_pusher", f64::from(u8::from(holding)));
        set("ir_front_c", if holding { 60.0 } else { 5.0 });
        let goal = if phase_of_episode > 0.6 {
            (phase_of_episode - 0.55) * 100.0 + noise
        } else {
            0.0
        };
        set("green_center", goal.max(0.0));
        set("green_left", (goal * 0.3).max(0.0));
        set("green_bottom", (goal * 0.5).max(0.0));
        set("wheel_left", rng.random_range(-100.0..100.0_f64).round());
        set("wheel_right", rng.random_range(-100.0..100.0_f64).round());
        set("block_distance", (1.5 - phase_of_episode).max(0.0));
        set("block_target_distance", 2.0 - 1.9 * phase_of_episode);
        set("target_distance", 2.2 - 2.0 * phase_of_episode);
        set("collided", f64::from(u8::from(rng.random_range(0.0..1.0) < 0.05)));
        set(
            "delivered",
            f64::from(u8::from(t + 1 == length && !length.is_multiple_of(3))),
        );
        set("step", t as f64);
        rows.push(row);
        t += 1;
        if t == length {
            t = 0;
            length = rng.random_range(40..80);
        }
    }
    rows
}
