//! The report's input: one [`RunSeries`] per finished run, checked and grouped by cell.

use std::collections::BTreeMap;

use super::error::{ReportError, ReportErrorKind};

/// One finished training run, as plain data: what the runner read from the simulator's task metrics.
#[derive(Debug, Clone, PartialEq)]
pub struct RunSeries {
    /// The task's name, e.g. `"avoid"`. Letters, digits, `_`, `-` and `.` (not first): it names files.
    pub task: String,
    /// The reward function's name, e.g. `"ground_truth"`. Same alphabet as `task`.
    pub reward: String,
    /// The run's seed.
    pub seed: u64,
    /// The task's primary metric, the same for every run of a task, with its unit as a suffix when it
    /// has one: `_m` metres, `_s` seconds, `_steps` steps, e.g. `"distance_without_collision_m"`,
    /// `"food_collected"`, `"delivered"`. Higher is better.
    pub metric_name: String,
    /// The metric of each training episode, in order.
    pub per_episode: Vec<f64>,
    /// The metric of the greedy evaluation after training.
    pub final_metric: f64,
}

/// A cell of the grid: one task and one reward function.
pub(crate) type CellKey = (String, String);

/// Checks every run (finite numbers, usable names, one metric name per task, no duplicates) and groups
/// them by `(task, reward)` in name order, each cell's runs in seed order. The order of `runs` does not
/// matter, so a report does not depend on which run finished first.
pub(crate) fn group_by_cell(runs: &[RunSeries]) -> Result<BTreeMap<CellKey, Vec<&RunSeries>>, ReportError> {
    if runs.is_empty() {
        return Err(ReportErrorKind::NoRuns.into());
    }
    let mut metric_of_task: BTreeMap<&str, &RunSeries> = BTreeMap::new();
    let mut cells: BTreeMap<CellKey, Vec<&RunSeries>> = BTreeMap::new();
    for run in runs {
        check_name(run, "task", &run.task)?;
        check_name(run, "reward", &run.reward)?;
        if run.metric_name.trim().is_empty() {
            return Err(invalid(run, "metric_name", "is empty".to_string()));
        }
        if !run.final_metric.is_finite() {
            return Err(invalid(
                run,
                "final_metric",
                format!("{} is not a finite number", run.final_metric),
            ));
        }
        if let Some((i, x)) = run.per_episode.iter().enumerate().find(|(_, x)| !x.is_finite()) {
            return Err(invalid(
                run,
                &format!("per_episode[{i}]"),
                format!("{x} is not a finite number"),
            ));
        }
        let first = *metric_of_task.entry(run.task.as_str()).or_insert(run);
        if first.metric_name != run.metric_name {
            return Err(invalid(
                run,
                "metric_name",
                format!(
                    "\"{}\" differs from \"{}\" of run {}/{}/seed {} of the same task",
                    run.metric_name, first.metric_name, first.task, first.reward, first.seed
                ),
            ));
        }
        cells
            .entry((run.task.clone(), run.reward.clone()))
            .or_default()
            .push(run);
    }
    for cell in cells.values_mut() {
        cell.sort_by_key(|run| run.seed);
        if let Some(pair) = cell.windows(2).find(|pair| pair[0].seed == pair[1].seed) {
            let run = pair[1];
            return Err(ReportErrorKind::DuplicateRun {
                task: run.task.clone(),
                reward: run.reward.clone(),
                seed: run.seed,
            }
            .into());
        }
    }
    Ok(cells)
}

fn check_name(run: &RunSeries, field: &str, name: &str) -> Result<(), ReportError> {
    let usable = !name.is_empty()
        && !name.starts_with('.')
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.'));
    if usable {
        Ok(())
    } else {
        Err(invalid(
            run,
            field,
            format!("{name:?} is not a usable name (letters, digits, '_', '-', '.'; not starting with '.')"),
        ))
    }
}

fn invalid(run: &RunSeries, field: &str, reason: String) -> ReportError {
    ReportErrorKind::InvalidRun {
        task: run.task.clone(),
        reward: run.reward.clone(),
        seed: run.seed,
        field: field.to_string(),
        reason,
    }
    .into()
}

/// A metric name for people: underscores become spaces and a unit suffix becomes a parenthesis,
/// `"distance_without_collision_m"` -> `("distance without collision", Some("m"))`.
pub(crate) fn metric_label(metric_name: &str) -> (String, Option<&'static str>) {
    const UNITS: [(&str, &str); 3] = [("_m", "m"), ("_s", "s"), ("_steps", "steps")];
    for (suffix, unit) in UNITS {
        if let Some(stem) = metric_name.strip_suffix(suffix).filter(|stem| !stem.is_empty()) {
            return (stem.replace('_', " "), Some(unit));
        }
    }
    (metric_name.replace('_', " "), None)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    pub(crate) fn run(task: &str, reward: &str, seed: u64, final_metric: f64) -> RunSeries {
        RunSeries {
            task: task.into(),
            reward: reward.into(),
            seed,
            metric_name: "food_collected".into(),
            per_episode: vec![0.0, 1.0, final_metric],
            final_metric,
        }
    }

    #[test]
    fn groups_by_cell_in_name_order_and_seed_order() {
        let runs = vec![
            run("collect", "observation", 2, 1.0),
            run("collect", "ground_truth", 1, 2.0),
            run("collect", "observation", 0, 3.0),
        ];
        let cells = group_by_cell(&runs).unwrap();
        let keys: Vec<_> = cells.keys().map(|(t, r)| format!("{t}/{r}")).collect();
        assert_eq!(keys, ["collect/ground_truth", "collect/observation"]);
        let seeds: Vec<u64> = cells[&("collect".into(), "observation".into())]
            .iter()
            .map(|r| r.seed)
            .collect();
        assert_eq!(seeds, [0, 2]);
    }

    #[test]
    fn rejects_bad_runs_naming_the_run_and_field() {
        let err = |runs: Vec<RunSeries>| group_by_cell(&runs).unwrap_err().to_string();
        assert_eq!(err(vec![]), "no finished runs to report on");

        let mut nan = run("avoid", "observation", 3, 1.0);
        nan.per_episode[1] = f64::NAN;
        assert_eq!(
            err(vec![nan]),
            "run avoid/observation/seed 3: field `per_episode[1]`: NaN is not a finite number"
        );
        assert_eq!(
            err(vec![run("avoid", "observation", 3, f64::INFINITY)]),
            "run avoid/observation/seed 3: field `final_metric`: inf is not a finite number"
        );
        assert_eq!(
            err(vec![run("../x", "observation", 3, 1.0)]),
            "run ../x/observation/seed 3: field `task`: \"../x\" is not a usable name \
             (letters, digits, '_', '-', '.'; not starting with '.')"
        );
        let mut other = run("avoid", "ground_truth", 1, 1.0);
        other.metric_name = "collisions".into();
        assert_eq!(
            err(vec![run("avoid", "observation", 3, 1.0), other]),
            "run avoid/ground_truth/seed 1: field `metric_name`: \"collisions\" differs from \
             \"food_collected\" of run avoid/observation/seed 3 of the same task"
        );
        assert_eq!(
            err(vec![
                run("avoid", "observation", 3, 1.0),
                run("avoid", "observation", 3, 2.0)
            ]),
            "run avoid/observation/seed 3 appears twice (merged shards that overlap?)"
        );
    }

    #[test]
    fn metric_labels_carry_their_units() {
        assert_eq!(
            metric_label("distance_without_collision_m"),
            ("distance without collision".into(), Some("m"))
        );
        assert_eq!(
            metric_label("steps_to_deliver_steps"),
            ("steps to deliver".into(), Some("steps"))
        );
        assert_eq!(metric_label("food_collected"), ("food collected".into(), None));
        assert_eq!(metric_label("_m"), (" m".into(), None));
    }
}
