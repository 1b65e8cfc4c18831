//! Quick timing: `cargo run -p robobo-sim --example speed`.
use std::time::Instant;

fn main() {
    for name in ["avoid", "collect", "push_home"] {
        let path = format!("{}/../../scenarios/tasks/{name}.ron", env!("CARGO_MANIFEST_DIR"));
        let task = robobo_sim::Task::from_path(path).unwrap();
        let mut env = robobo_sim::Env::new(&task).unwrap();
        let n = env.num_actions();
        let start = Instant::now();
        let mut steps = 0u64;
        let mut seed = 0;
        while steps < 20_000 {
            let r = env.step((steps as usize * 7 + 3) % n).unwrap();
            steps += 1;
            if r.done() {
                seed += 1;
                env.reset(seed);
            }
        }
        let s = start.elapsed().as_secs_f64();
        println!("{name}: {:.0} steps/s", steps as f64 / s);
    }
}
