//! reward-fsm on an environment that is not Robobo: a 6x6 grid where an agent must fetch a key, then
//! open a door. The reward machine (two phases, potential-based shaping, a success terminal and a time
//! limit) turns the grid's signals into rewards; a tabular Q-learner uses the machine's phase as part of
//! its state and learns from counterfactual experience (CRM): every step updates the Q-values of every
//! phase, with the rewards `evaluate_from_every_phase` gives.
//!
//! Run with `cargo run -p reward-fsm --example grid_world`.

use reward_fsm::{Counterfactual, Machine, TerminalKind};

const MACHINE: &str = r#"
Machine(
    name: "key_then_door",
    signals: { "key_distance": Number, "door_distance": Number, "has_key": Bool, "at_door": Bool, "bumped": Bool },
    initial: "find_key",
    phases: [
        Phase(
            name: "find_key",
            potential: "-key_distance",
            terms: [Term(name: "time", weight: -0.01, expr: "true"), Term(name: "bump", weight: -0.1, expr: "bumped")],
            transitions: [Transition(name: "picked_up", to: "go_to_door", when: "has_key")],
        ),
        Phase(
            name: "go_to_door",
            on_enter: 1.0,
            potential: "-door_distance",
            terms: [Term(name: "time", weight: -0.01, expr: "true"), Term(name: "bump", weight: -0.1, expr: "bumped")],
        ),
    ],
    terminals: [
        Terminal(name: "opened", kind: Terminated, when: "at_door && has_key", reward: 10.0, phases: ["go_to_door"]),
        Terminal(name: "time_limit", kind: Truncated, when: "episode_step >= 60"),
    ],
)"#;

const SIZE: i32 = 6;
const KEY: (i32, i32) = (4, 1);
const DOOR: (i32, i32) = (5, 5);
/// The grid's signals, in its own order (it has more than the machine reads).
const SIGNALS: [&str; 7] = [
    "x",
    "y",
    "key_distance",
    "door_distance",
    "has_key",
    "at_door",
    "bumped",
];
const MOVES: [(i32, i32); 4] = [(0, 1), (0, -1), (-1, 0), (1, 0)];

/// The grid world: position, whether the key is held, and the signal table after the last step.
struct Grid {
    pos: (i32, i32),
    has_key: bool,
    signals: [f64; 7],
}

impl Grid {
    fn reset() -> Grid {
        let mut grid = Grid {
            pos: (0, 0),
            has_key: false,
            signals: [0.0; 7],
        };
        grid.observe(false);
        grid
    }

    fn step(&mut self, action: usize) {
        let (dx, dy) = MOVES[action];
        let next = (self.pos.0 + dx, self.pos.1 + dy);
        let bumped = !(0..SIZE).contains(&next.0) || !(0..SIZE).contains(&next.1);
        if !bumped {
            self.pos = next;
        }
        self.has_key |= self.pos == KEY;
        self.observe(bumped);
    }

    fn observe(&mut self, bumped: bool) {
        let manhattan = |(x, y): (i32, i32)| f64::from((self.pos.0 - x).abs() + (self.pos.1 - y).abs());
        let flag = |b: bool| f64::from(u8::from(b));
        self.signals = [
            f64::from(self.pos.0),
            f64::from(self.pos.1),
            manhattan(KEY),
            manhattan(DOOR),
            flag(self.has_key),
            flag(self.pos == DOOR),
            flag(bumped),
        ];
    }

    fn cell(&self) -> usize {
        (self.pos.1 * SIZE + self.pos.0) as usize
    }
}

/// A small deterministic generator (SplitMix64), so the example prints the same numbers every run.
struct Rng(u64);

impl Rng {
    fn next_f64(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
}

fn argmax(values: &[f64]) -> usize {
    let mut best = 0;
    for (i, v) in values.iter().enumerate() {
        if *v > values[best] {
            best = i;
        }
    }
    best
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let machine = Machine::from_ron_str(MACHINE, "key_then_door.ron")?;
    println!("{}", machine.summary());
    let gamma = 0.95;
    let mut bound = machine.bind(&SIGNALS, gamma)?;
    let phases = bound.num_phases();
    let cells = (SIZE * SIZE) as usize;
    // Q[phase][cell][action]
    let mut q = vec![vec![[0.0f64; 4]; cells]; phases];
    let mut rng = Rng(7);
    let mut counterfactuals = vec![Counterfactual::default(); phases];
    let (alpha, episodes) = (0.5, 300);
    let (mut returns, mut successes) = (0.0, 0);

    for episode in 1..=episodes {
        let epsilon = (1.0 - f64::from(episode) / 200.0).max(0.05);
        let mut grid = Grid::reset();
        bound.reset_with(&grid.signals)?;
        loop {
            let (cell, phase) = (grid.cell(), bound.phase());
            let action = if rng.next_f64() < epsilon {
                (rng.next_f64() * 4.0) as usize % 4
            } else {
                argmax(&q[phase][cell])
            };
            grid.step(action);
            // Counterfactual experience: the same grid transition, seen from every phase.
            bound.evaluate_from_every_phase(&grid.signals, &mut counterfactuals)?;
            for (u, cf) in counterfactuals.iter().enumerate() {
                let bootstrap = if cf.termination == Some(TerminalKind::Terminated) {
                    0.0
                } else {
                    gamma
                        * q[cf.next_phase][grid.cell()]
                            .iter()
                            .copied()
                            .fold(f64::MIN, f64::max)
                };
                let target = cf.reward + bootstrap;
                q[u][cell][action] += alpha * (target - q[u][cell][action]);
            }
            let outcome = bound.step(&grid.signals)?;
            if let Some(end) = outcome.termination {
                successes += usize::from(end.kind == TerminalKind::Terminated);
                break;
            }
        }
        // The undiscounted sum without the shaping (which adds (1 - gamma) * |Phi| per step here).
        returns += bound.episode_stats().reward - bound.episode_stats().shaping;
        if episode % 50 == 0 {
            let stats = bound.episode_stats();
            println!(
                "episodes {:>3}-{episode:>3}: mean unshaped return {:>6.2}, opened the door {successes:>2}/50; last episode {} steps, phases {:?}",
                episode - 49,
                returns / 50.0,
                stats.steps,
                stats.phase_steps
            );
            returns = 0.0;
            successes = 0;
        }
    }

    // The greedy policy: fetch the key (4 + 1 = 5 moves), then the door (1 + 4 = 5 moves).
    let mut grid = Grid::reset();
    bound.reset_with(&grid.signals)?;
    let mut path = vec![grid.pos];
    loop {
        grid.step(argmax(&q[bound.phase()][grid.cell()]));
        path.push(grid.pos);
        if bound.step(&grid.signals)?.termination.is_some() {
            break;
        }
    }
    let stats = bound.episode_stats();
    println!("greedy: {} steps {:?}", stats.steps, path);
    println!(
        "greedy: ended by {:?}, return {:.2}",
        stats.termination.map(|(kind, _)| kind),
        stats.reward
    );
    for (name, sum) in machine.term_names().iter().zip(&stats.term_sums) {
        println!("greedy: term {name} {sum:+.2}");
    }
    println!(
        "greedy: bonus {:+.2}, terminal {:+.2}, shaping {:+.2}",
        stats.bonus, stats.terminal_reward, stats.shaping
    );
    Ok(())
}
