//! The grid as a person watches it: an overall progress bar, and a line per finished run.

use indicatif::{ProgressBar, ProgressStyle};

use crate::error::Result;
use crate::{GridOptions, GridOutcome, RunEvent, Validated, describe};

/// Runs the grid with a progress bar on standard error and a line per run, then writes the report of
/// every finished run in the output directory.
pub fn run_grid_with_progress(grid: &Validated, options: &GridOptions) -> Result<GridOutcome> {
    let total = options.shard.select(crate::runs_of(&grid.preset)).len() as u64;
    let bar = ProgressBar::new(total);
    bar.set_style(
        ProgressStyle::with_template("{elapsed_precise} [{bar:40}] {pos}/{len} runs, eta {eta}")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    eprintln!(
        "grid {}: {} runs (shard {}) on {} threads into {}",
        grid.preset.name,
        total,
        options.shard,
        options.jobs,
        options.out.display()
    );
    // A line per run whether or not the bar is drawn (it is hidden when standard error is not a terminal).
    let say = |line: String| {
        if bar.is_hidden() {
            eprintln!("{line}");
        } else {
            bar.println(line);
        }
        bar.inc(1);
    };
    let outcome = crate::run_grid(grid, options, |event| match event {
        RunEvent::Kept(result) => say(format!("kept  {}", describe(result))),
        RunEvent::Finished(result) => say(format!("done  {}", describe(result))),
        RunEvent::Failed(key, error) => say(format!("FAIL  {}: {error}", key.id())),
    });
    bar.finish_and_clear();
    let outcome = outcome?;
    crate::write_report(
        &options.out,
        &crate::collect_results(std::slice::from_ref(&options.out))?,
    )?;
    Ok(outcome)
}
