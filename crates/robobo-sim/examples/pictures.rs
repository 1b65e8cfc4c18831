//! Saves a top-down frame (camera inset) per task after a few steps:
//! `cargo run -p robobo-sim --example pictures -- /tmp`.
fn main() -> Result<(), Box<dyn std::error::Error>> {
    let out = std::env::args().nth(1).unwrap_or_else(|| ".".into());
    for name in ["avoid", "collect", "push_home"] {
        let path = format!("{}/../../scenarios/tasks/{name}.ron", env!("CARGO_MANIFEST_DIR"));
        let task = robobo_sim::Task::from_path(path)?;
        let mut env = robobo_sim::Env::new(&task)?;
        env.reset(3);
        for _ in 0..3 {
            env.step(0)?;
        }
        robobo_sim::save_png(&robobo_sim::render_frame(&env, 480), format!("{out}/{name}.png"))?;
        robobo_sim::save_png(
            &robobo_sim::render_camera(&env, 6),
            format!("{out}/{name}_camera.png"),
        )?;
    }
    Ok(())
}
