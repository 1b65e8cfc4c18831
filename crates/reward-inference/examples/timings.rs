//! How long inference takes against the number of episodes, the states of the machine behind them and
//! the number of labels. Measures, asserts nothing:
//! `cargo run -p reward-inference --example timings [CASE|all [SECONDS [plain]]]` prints one line per
//! case (wall-clock time of the whole `infer` call, of proving the size below the result impossible,
//! and of finding the result; "-" when the lower bound is the result), each with a time limit (60 s by
//! default); `plain` turns symmetry breaking off.
//!
//! Two families of generators:
//! - `task`: a sequence task as in the office world: state p advances on its own label, the last one
//!   pays 1 and ends the episode, a hazard label ends it paying 0, every other label set stays (sparse
//!   rewards: states differ only in what they wait for). Episodes are grid-world walks: no label on
//!   half of the steps, one random label on the others.
//! - `random`: uniformly random machines (targets, rewards 0 or 1, 2% of transitions ending the episode),
//!   read on uniformly random label sets.

use std::time::{Duration, Instant};

use reward_inference::{Episode, Error, InferenceOptions, Step, infer};

/// splitmix64.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
}

/// `table[p][mask] = (target, reward, terminated)`.
type Table = Vec<Vec<(usize, f64, bool)>>;

fn task(rng: &mut Rng, states: usize, labels: usize) -> Table {
    let hazard = 1usize << (labels - 1);
    let goals: Vec<usize> = (0..states).map(|_| 1 << rng.below(labels - 1)).collect();
    (0..states)
        .map(|p| {
            (0..1usize << labels)
                .map(|mask| {
                    if mask & hazard != 0 {
                        (p, 0.0, true)
                    } else if mask == goals[p] {
                        if p + 1 == states {
                            (p, 1.0, true)
                        } else {
                            (p + 1, 0.0, false)
                        }
                    } else {
                        (p, 0.0, false)
                    }
                })
                .collect()
        })
        .collect()
}

fn random(rng: &mut Rng, states: usize, labels: usize) -> Table {
    (0..states)
        .map(|_| {
            (0..1usize << labels)
                .map(|_| (rng.below(states), rng.below(2) as f64, rng.below(50) == 0))
                .collect()
        })
        .collect()
}

fn episodes(
    rng: &mut Rng,
    table: &Table,
    labels: usize,
    count: usize,
    len: usize,
    grid: bool,
) -> Vec<Episode> {
    let names: Vec<String> = (0..labels)
        .map(|i| ((b'a' + i as u8) as char).to_string())
        .collect();
    (0..count)
        .map(|_| {
            let mut p = 0;
            let mut steps = Vec::new();
            for _ in 0..1 + rng.below(len) {
                let mask = if !grid {
                    rng.below(1 << labels)
                } else if rng.below(2) == 0 {
                    0
                } else {
                    // The hazard (the last label) half as often as each other label, so that walks get far.
                    let others = labels - 1;
                    let r = rng.below(2 * others + 1);
                    if r == 2 * others {
                        1 << others
                    } else {
                        1 << (r % others)
                    }
                };
                let (target, reward, terminated) = table[p][mask];
                steps.push(Step {
                    labels: (0..labels)
                        .filter(|i| mask & (1 << i) != 0)
                        .map(|i| names[i].clone())
                        .collect(),
                    reward,
                    terminated,
                });
                if terminated {
                    break;
                }
                p = target;
            }
            Episode::new(steps)
        })
        .collect()
}

fn main() {
    // (family, states, labels, episodes, maximum length)
    let cases: &[(&str, usize, usize, usize, usize)] = &[
        ("task", 3, 3, 100, 40),
        ("task", 3, 3, 1000, 40),
        ("task", 3, 3, 10000, 40),
        ("task", 5, 4, 300, 60),
        ("task", 5, 6, 300, 60),
        ("task", 6, 5, 500, 60),
        ("task", 8, 6, 1000, 100),
        ("task", 10, 8, 1000, 100),
        ("task", 12, 8, 2000, 150),
        ("random", 3, 2, 300, 12),
        ("random", 5, 2, 300, 20),
        ("random", 5, 4, 300, 20),
        ("random", 8, 2, 1000, 20),
        ("random", 8, 4, 1000, 20),
        ("random", 12, 3, 2000, 30),
        ("random", 16, 3, 3000, 30),
        ("random", 20, 3, 2000, 30),
        ("random", 20, 3, 5000, 40),
    ];
    println!(
        "{:<7} {:>6} {:>6} {:>8} {:>8} | {:>6} {:>10} {:>10} {:>10} {:>8} {:>9}",
        "family",
        "states",
        "labels",
        "episodes",
        "steps",
        "found",
        "total",
        "unsat n-1",
        "sat n",
        "vars",
        "clauses"
    );
    // Optional arguments: the index of the one case to run (or "all"), the time limit in seconds, and
    // "plain" for no symmetry breaking.
    let args: Vec<String> = std::env::args().skip(1).collect();
    let only: Option<usize> = args.first().and_then(|a| a.parse().ok());
    let limit = args.get(1).and_then(|a| a.parse().ok()).unwrap_or(60.0);
    for (i, &(family, states, labels, count, len)) in cases.iter().enumerate() {
        if only.is_some_and(|o| o != i) {
            continue;
        }
        let mut rng = Rng(1000 + i as u64);
        let table = match family {
            "task" => task(&mut rng, states, labels),
            _ => random(&mut rng, states, labels),
        };
        let data = episodes(&mut rng, &table, labels, count, len, family == "task");
        let steps: usize = data.iter().map(|e| e.steps.len()).sum();
        let names: Vec<String> = (0..labels)
            .map(|i| ((b'a' + i as u8) as char).to_string())
            .collect();
        let options = InferenceOptions {
            max_states: 24,
            time_limit: Some(Duration::from_secs_f64(limit)),
            symmetry_breaking: args.get(2).is_none_or(|a| a != "plain"),
            ..Default::default()
        };
        let start = Instant::now();
        let result = infer(&data, &names, &options);
        let total = start.elapsed();
        let head = format!("{family:<7} {states:>6} {labels:>6} {count:>8} {steps:>8} |");
        match result {
            Ok(inferred) => {
                let attempts = inferred.attempts();
                let last = &attempts[attempts.len() - 1];
                let unsat = attempts.len().checked_sub(2).map_or("-".to_string(), |i| {
                    format!("{:.3} s", attempts[i].duration.as_secs_f64())
                });
                println!(
                    "{head} {:>6} {:>8.3} s {:>10} {:>8.3} s {:>8} {:>9}",
                    inferred.states(),
                    total.as_secs_f64(),
                    unsat,
                    last.duration.as_secs_f64(),
                    last.variables,
                    last.clauses
                );
            }
            Err(Error::TimeLimit { tried, .. }) => {
                println!(
                    "{head} time limit ({limit} s) reached while trying {tried} states ({:.1} s)",
                    total.as_secs_f64()
                );
            }
            Err(e) => println!("{head} error: {e}"),
        }
    }
}
