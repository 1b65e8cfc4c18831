//! Are the tasks solvable from their observations? Hand-written policies against random ones, 20
//! seeds each: `cargo run --release -p robobo-sim --example heuristics`.
use rand::{Rng, SeedableRng};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    for name in ["avoid", "collect", "push_home"] {
        let path = format!("{}/../../scenarios/tasks/{name}.ron", env!("CARGO_MANIFEST_DIR"));
        let task = robobo_sim::Task::from_path(path)?;
        let mut env = robobo_sim::Env::new(&task)?;
        let names: Vec<String> = env.action_names().iter().map(|s| s.to_string()).collect();
        let a = |n: &str| names.iter().position(|x| x == n).unwrap_or(0);
        for heuristic in [false, true] {
            let mut total = 0.0;
            let mut collisions = 0;
            let mut steps = 0;
            for seed in 0..20u64 {
                env.reset(seed);
                let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
                let mut t = 0u32;
                loop {
                    let s = env.signals().to_vec();
                    let sig = |n: &str| s[robobo_sim::signal_index(n).unwrap()];
                    let action = if !heuristic {
                        rng.random_range(0..env.num_actions())
                    } else {
                        t += 1;
                        let front = sig("ir_front_c").max(sig("ir_front_l")).max(sig("ir_front_r"));
                        let side_l = sig("ir_front_ll");
                        let side_r = sig("ir_front_rr");
                        let (gl, gc, gr) = (sig("green_left"), sig("green_center"), sig("green_right"));
                        match name {
                            "avoid" => {
                                if front > 20.0 || side_l > 40.0 {
                                    a("right")
                                } else if side_r > 40.0 {
                                    a("left")
                                } else if t.is_multiple_of(2) {
                                    a("forward_left")
                                } else {
                                    a("forward_right")
                                }
                            }
                            "collect" => {
                                if gl + gc + gr == 0.0 {
                                    if front > 20.0 {
                                        a("right")
                                    } else if t % 6 < 3 {
                                        a("forward_left")
                                    } else {
                                        a("left")
                                    }
                                } else if gl > gc && gl > gr {
                                    a("slight_left")
                                } else if gr > gc && gr > gl {
                                    a("right")
                                } else if t.is_multiple_of(2) {
                                    a("forward_left")
                                } else {
                                    a("forward_right")
                                }
                            }
                            _ => {
                                let (rl, rc, rr) = (sig("red_left"), sig("red_center"), sig("red_right"));
                                if sig("red_bottom") > 0.0 && rc > rl.max(rr) {
                                    // Carrying: steer toward the green target.
                                    if gl > gc && gl > gr {
                                        a("left")
                                    } else if gr > gc && gr > gl {
                                        a("right")
                                    } else {
                                        a("forward")
                                    }
                                } else if rl > rc && rl > rr {
                                    a("left")
                                } else if rr > rc && rr > rl {
                                    a("right")
                                } else if rc > 0.0 {
                                    a("forward")
                                } else {
                                    a("left")
                                }
                            }
                        }
                    };
                    let r = env.step(action)?;
                    if r.done() {
                        break;
                    }
                }
                let m = env.episode_metrics();
                total += m.primary;
                collisions += m.collisions;
                steps += m.steps;
            }
            println!(
                "{name:10} {:9}: mean primary {:.3} ({}), collisions/episode {:.1}, steps/episode {:.0}",
                if heuristic { "heuristic" } else { "random" },
                total / 20.0,
                task.kind.primary_metric().0,
                collisions as f64 / 20.0,
                steps as f64 / 20.0
            );
        }
    }
    Ok(())
}
