//! A grid run from Rust code, as `robobo-lab grid --preset smoke` runs it: every reward machine on every
//! task for a few episodes, then the report. Run it with
//! `cargo run --release -p robobo-runner --example grid_from_rust -- [OUT_DIR]`.
//!
//! The crates it needs: `robobo-runner` (the grid) and `robobo-compose` (scenario names).

use std::path::PathBuf;

use robobo_compose::{Kind, Scenarios};
use robobo_runner::{
    CodeVersion, GridOptions, Preset, Shard, collect_results, run_grid, validate, write_report,
};

fn main() -> Result<(), robobo_runner::Error> {
    let out = std::env::args_os()
        .nth(1)
        .map_or_else(|| PathBuf::from("runs/smoke-from-rust"), PathBuf::from);
    // Names resolve in ./scenarios first, then among the files built into the crates.
    let scenarios = Scenarios::new("scenarios");
    let preset = Preset::load(&scenarios.resolve(Kind::Grid, "smoke")?)?;
    let grid = validate(preset, &scenarios)?;
    let options = GridOptions {
        out: out.clone(),
        shard: Shard::WHOLE,
        resume: false,
        overwrite: true,
        jobs: std::thread::available_parallelism().map_or(1, |n| n.get()),
        code: CodeVersion::of_runner(),
    };
    let outcome = run_grid(&grid, &options, |_event| {})?;
    write_report(&out, &collect_results(std::slice::from_ref(&out))?)?;
    for result in &outcome.results {
        println!("{}", robobo_runner::describe(result));
    }
    println!("report: {}", out.join("report.html").display());
    Ok(())
}
