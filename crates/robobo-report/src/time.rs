//! Where a grid's time went: each run's [`TimeBreakdown`], summed per cell into `time.csv` and the
//! "Where the time went" table of `summary.md` and `report.html`.
//!
//! Timings depend on the machine, so they stay out of `summary.csv` (which a merged grid reproduces byte
//! for byte) and out of every comparison of results.

use std::fmt::Write as _;
use std::path::PathBuf;

use serde::Serialize;

use super::breakdown::{TIME_PARTS, TimeBreakdown};
use super::error::{ReportError, ReportErrorKind};
use super::runs::RunSeries;

/// One cell's time: the sum of its runs' breakdowns.
#[derive(Debug, Clone, PartialEq)]
pub struct CellTime {
    /// The task.
    pub task: String,
    /// The reward function.
    pub reward: String,
    /// The runs whose breakdown is summed (a run whose results have no `time` is not counted).
    pub runs: usize,
    /// The sum.
    pub time: TimeBreakdown,
}

/// Sums the breakdowns of `runs` per cell, in name order; runs without one are left out, cells without
/// any are absent (an empty list when no run has a breakdown).
pub fn cell_times(runs: &[RunSeries]) -> Vec<CellTime> {
    let mut cells: std::collections::BTreeMap<(&str, &str), CellTime> = Default::default();
    for run in runs {
        let Some(time) = &run.time else { continue };
        let cell = cells
            .entry((run.task.as_str(), run.reward.as_str()))
            .or_insert_with(|| CellTime {
                task: run.task.clone(),
                reward: run.reward.clone(),
                runs: 0,
                time: TimeBreakdown::default(),
            });
        cell.runs += 1;
        cell.time = cell.time.plus(time);
    }
    cells.into_values().collect()
}

/// The sum over cells.
pub fn total_time(cells: &[CellTime]) -> TimeBreakdown {
    (cells.iter()).fold(TimeBreakdown::default(), |sum, c| sum.plus(&c.time))
}

/// One row of `time.csv`. (Spelled out rather than `#[serde(flatten)]`: the csv crate cannot write the
/// map a flattened struct becomes.)
#[derive(Serialize)]
struct TimeRow<'a> {
    task: &'a str,
    reward: &'a str,
    runs: usize,
    train_steps: u64,
    simulate_s: f64,
    reward_machine_s: f64,
    act_s: f64,
    replay_s: f64,
    update_s: f64,
    evaluation_s: f64,
    output_s: f64,
    other_s: f64,
    total_s: f64,
    training_us_per_step: Option<f64>,
}

/// The bytes of `time.csv`: a row per cell and a last row `all,all` for the whole grid; seconds at full
/// precision.
pub(crate) fn time_csv(cells: &[CellTime]) -> Result<Vec<u8>, ReportError> {
    let cells = with_grid_total(cells);
    let rows: Vec<TimeRow> = (cells.iter())
        .map(|c| {
            let t = &c.time;
            TimeRow {
                task: &c.task,
                reward: &c.reward,
                runs: c.runs,
                train_steps: t.train_steps,
                simulate_s: t.simulate_s,
                reward_machine_s: t.reward_machine_s,
                act_s: t.act_s,
                replay_s: t.replay_s,
                update_s: t.update_s,
                evaluation_s: t.evaluation_s,
                output_s: t.output_s,
                other_s: t.other_s,
                total_s: t.total_s(),
                training_us_per_step: t.training_us_per_step(),
            }
        })
        .collect();
    crate::csv_table::csv_bytes(&rows).map_err(|e| {
        ReportErrorKind::Table {
            path: PathBuf::from("time.csv"),
            message: e.to_string(),
        }
        .into()
    })
}

/// The cells, then the whole grid as a last cell named `all` / `all`: the rows of both tables.
fn with_grid_total(cells: &[CellTime]) -> Vec<CellTime> {
    let grid = CellTime {
        task: "all".to_string(),
        reward: "all".to_string(),
        runs: cells.iter().map(|c| c.runs).sum(),
        time: total_time(cells),
    };
    cells.iter().cloned().chain([grid]).collect()
}

/// The rows of the time table, as text cells: cell, runs, total seconds, the training loop's measured
/// microseconds per step, then each part's share of the total in percent. The last row is the grid.
pub(crate) fn time_table(cells: &[CellTime]) -> Vec<Vec<String>> {
    let rows = with_grid_total(cells);
    let grid = rows.len() - 1;
    (rows.iter().enumerate())
        .map(|(i, c)| {
            let name = if i == grid {
                "all".to_string()
            } else {
                format!("{} / {}", c.task, c.reward)
            };
            let all = c.time.total_s();
            let mut row = vec![
                name,
                c.runs.to_string(),
                format!("{all:.1}"),
                (c.time.training_us_per_step()).map_or_else(|| "-".to_string(), |us| format!("{us:.0}")),
            ];
            row.extend((c.time.seconds().iter()).map(|s| format!("{:.1}", percent(*s, all))));
            row
        })
        .collect()
}

fn percent(part: f64, all: f64) -> f64 {
    if all > 0.0 { 100.0 * part / all } else { 0.0 }
}

/// The header of [`time_table`].
pub(crate) fn time_table_header() -> Vec<String> {
    let mut header: Vec<String> = ["cell", "runs", "total s", "training us/step"]
        .map(String::from)
        .to_vec();
    header.extend(TIME_PARTS.iter().map(|p| format!("{p} %")));
    header
}

/// The explanation printed under the table.
pub(crate) const TIME_TABLE_NOTE: &str = "Wall time of the runs, summed per cell (runs in parallel overlap, \
so the grid's own wall time is shorter). Training us/step: the training loop's measured parts (simulate, \
reward machine, act, replay, update) per training step. Each part's share of the total: measured where it \
happens with the monotonic clock; other = what no timer covered (run set-up, the episode loop's \
bookkeeping). Machine-dependent, so not in summary.csv; the numbers are in time.csv.";

/// The time table as Markdown, empty when no run has a breakdown.
pub(crate) fn time_markdown(cells: &[CellTime]) -> String {
    if cells.is_empty() {
        return String::new();
    }
    let header = time_table_header();
    let mut out = String::from("\n## Where the time went\n\n");
    let _ = writeln!(out, "| {} |", header.join(" | "));
    let _ = writeln!(out, "| --- |{}", " ---: |".repeat(header.len() - 1));
    for row in time_table(cells) {
        let _ = writeln!(out, "| {} |", row.join(" | "));
    }
    let _ = writeln!(out, "\n{TIME_TABLE_NOTE}");
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::runs::tests::run;

    fn breakdown(base: f64, steps: u64) -> TimeBreakdown {
        TimeBreakdown {
            simulate_s: base,
            reward_machine_s: base / 10.0,
            act_s: base / 5.0,
            replay_s: base / 4.0,
            update_s: 2.0 * base,
            evaluation_s: 0.5,
            output_s: 0.25,
            other_s: 0.3,
            train_steps: steps,
        }
    }

    #[test]
    fn cells_sum_their_runs_and_skip_runs_without_a_breakdown() {
        let mut runs = vec![
            run("collect", "rf1", 0, 1.0),
            run("collect", "rf1", 1, 1.0),
            run("collect", "rf1", 2, 1.0),
            run("avoid", "rf1", 0, 1.0),
        ];
        runs[0].time = Some(breakdown(1.0, 1000));
        runs[1].time = Some(breakdown(3.0, 3000));
        runs[3].time = Some(breakdown(2.0, 500));
        let cells = cell_times(&runs);
        assert_eq!(cells.len(), 2);
        assert_eq!((cells[0].task.as_str(), cells[0].runs), ("avoid", 1));
        let collect = &cells[1];
        assert_eq!((collect.runs, collect.time.train_steps), (2, 4000));
        assert_eq!(collect.time.simulate_s, 4.0);
        assert_eq!(collect.time.update_s, 8.0);
        assert_eq!(collect.time.evaluation_s, 1.0);
        // 4 + 0.4 + 0.8 + 1 + 8 = 14.2 s of training parts over 4000 steps: 3550 us per step.
        assert!((collect.time.training_us_per_step().unwrap() - 3550.0).abs() < 1e-9);
        // Total: 14.2 + 2 * (0.5 + 0.25 + 0.3) = 16.3 s.
        assert!((collect.time.total_s() - 16.3).abs() < 1e-12);
        let total = total_time(&cells);
        assert_eq!(total.train_steps, 4500);
        // avoid: 2 + 0.2 + 0.4 + 0.5 + 4 + 1.05 = 8.15 s.
        assert!((total.total_s() - (16.3 + 8.15)).abs() < 1e-12);
        assert!(cell_times(&[run("avoid", "rf1", 0, 1.0)]).is_empty());
    }

    #[test]
    fn the_table_gives_shares_in_percent_and_a_grid_row() {
        let mut runs = vec![run("collect", "rf1", 0, 1.0)];
        runs[0].time = Some(breakdown(1.0, 1000));
        let cells = cell_times(&runs);
        let table = time_table(&cells);
        assert_eq!(table.len(), 2);
        // Total 1 + 0.1 + 0.2 + 0.25 + 2 + 1.05 = 4.6 s; update is 2 / 4.6 = 43.48 %.
        assert_eq!(
            table[0][..4],
            ["collect / rf1", "1", "4.6", "3550"].map(String::from)
        );
        assert_eq!(table[0][4 + 4], "43.5");
        assert_eq!(table[1][0], "all");
        assert_eq!(table[1][1..], table[0][1..]);
        assert_eq!(time_table_header().len(), table[0].len());
        let csv = String::from_utf8(time_csv(&cells).unwrap()).unwrap();
        let mut lines = csv.lines();
        assert_eq!(
            lines.next().unwrap(),
            "task,reward,runs,train_steps,simulate_s,reward_machine_s,act_s,replay_s,update_s,\
             evaluation_s,output_s,other_s,total_s,training_us_per_step"
        );
        let row: Vec<String> = lines.next().unwrap().split(',').map(String::from).collect();
        assert_eq!(
            row[..9],
            ["collect", "rf1", "1", "1000", "1.0", "0.1", "0.2", "0.25", "2.0"].map(String::from)
        );
        let number = |i: usize| row[i].parse::<f64>().unwrap();
        assert!((number(12) - 4.6).abs() < 1e-12 && (number(13) - 3550.0).abs() < 1e-9);
        assert!(lines.next().unwrap().starts_with("all,all,1,1000,"));
        assert!(time_markdown(&[]).is_empty());
        assert!(time_markdown(&cells).contains("| collect / rf1 | 1 | 4.6 | 3550 |"));
    }
}
