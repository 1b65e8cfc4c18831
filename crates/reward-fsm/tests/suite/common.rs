//! Helpers shared by the integration tests: the seed-002 machine, a scripted signal table in an
//! environment's own order, and a readable trace of steps.

use std::fmt::Write as _;

use reward_fsm::{BoundMachine, Machine, StepOutcome};

/// The test copy of seed 002's four-phase machine.
pub const SEED002: &str = include_str!("../machines/seed002.ron");

/// The environment's signal order: not the machine's, and with signals the machine does not read.
pub const ENV_SIGNALS: [&str; 16] = [
    "ir_front_c",
    "wheel_left",
    "wheel_right",
    "red_left",
    "red_center",
    "red_right",
    "red_bottom",
    "green_left",
    "green_center",
    "green_bottom",
    "block_in_pusher",
    "target_distance",
    "delivered",
    "collided",
    "speed",
    "step",
];

pub fn seed002() -> Machine {
    Machine::from_ron_str(SEED002, "seed002.ron").unwrap()
}

/// A signal table that scripts change between steps.
#[derive(Debug, Clone)]
pub struct World {
    pub values: Vec<f64>,
}

impl World {
    pub fn new() -> Self {
        World {
            values: vec![0.0; ENV_SIGNALS.len()],
        }
    }

    pub fn set(&mut self, name: &str, value: f64) -> &mut Self {
        let i = ENV_SIGNALS
            .iter()
            .position(|n| *n == name)
            .unwrap_or_else(|| panic!("no signal {name}"));
        self.values[i] = value;
        self
    }
}

/// One line per step: step, phase -> next, rule, reward and its parts, non-zero terms, termination.
pub fn trace_line(machine: &Machine, step: usize, outcome: &StepOutcome<'_>) -> String {
    let phases: Vec<&str> = machine.phase_names().collect();
    let mut line = format!(
        "{step:>2} {:<8} -> {:<8} {:<12} reward {:+.6}",
        phases[outcome.phase],
        phases[outcome.next_phase],
        outcome.transition.map_or("-", |t| t.name),
        outcome.reward
    );
    for (name, value) in machine.term_names().iter().zip(outcome.terms) {
        if *value != 0.0 {
            let _ = write!(line, " | {name} {value:+.6}");
        }
    }
    if outcome.bonus != 0.0 {
        let _ = write!(line, " | bonus {:+.6}", outcome.bonus);
    }
    if outcome.shaping != 0.0 {
        let _ = write!(line, " | shaping {:+.6}", outcome.shaping);
    }
    if let Some(t) = outcome.termination {
        let _ = write!(
            line,
            " | {:?} by {} {:+.6}",
            t.kind, t.reason, outcome.terminal_reward
        );
    }
    line
}

/// Runs a script (the signal changes before each step) and returns the trace and the rewards.
pub fn run_script(
    bound: &mut BoundMachine,
    world: &mut World,
    script: &[&[(&str, f64)]],
) -> (String, Vec<f64>) {
    let machine = bound.machine().clone();
    let mut out = String::new();
    let mut rewards = Vec::new();
    for (i, changes) in script.iter().enumerate() {
        for (name, value) in *changes {
            world.set(name, *value);
        }
        let outcome = bound.step(&world.values).unwrap();
        rewards.push(outcome.reward);
        out.push_str(&trace_line(&machine, i + 1, &outcome));
        out.push('\n');
    }
    (out, rewards)
}

/// Asserts two reward sequences agree to 1e-12.
pub fn assert_rewards(actual: &[f64], expected: &[f64]) {
    assert_eq!(actual.len(), expected.len(), "{actual:?} vs {expected:?}");
    for (i, (a, e)) in actual.iter().zip(expected).enumerate() {
        assert!(
            (a - e).abs() < 1e-12,
            "step {}: reward {a}, expected {e} (all: {actual:?})",
            i + 1
        );
    }
}
