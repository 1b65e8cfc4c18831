//! The report's input: one [`RunSeries`] per finished run, checked and grouped by cell.

use std::collections::BTreeMap;

use super::breakdown::TimeBreakdown;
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
    /// The task's primary metric, the same for every run of a task. Higher is better.
    pub metric: Metric,
    /// The metric of each training episode, in order.
    pub per_episode: Vec<f64>,
    /// The metric of the greedy evaluation after training.
    pub final_metric: f64,
    /// The task metrics besides the primary one, of the greedy evaluation.
    pub secondary: Secondary,
    /// Where the run's wall time went, when the runner measured it.
    pub time: Option<TimeBreakdown>,
    /// The Q-values' scale after each training episode (the mean max-Q over the run's probe set; `None`
    /// where it was not finite); empty when the run's results have none.
    pub max_q: Vec<Option<f64>>,
}

/// A task metric's name and unit, as the task declares them: `("distance_without_collision", "m")`,
/// `("food_collected", "blocks")`, `("delivered", "0/1")`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Metric {
    /// The metric's name, e.g. `"food_collected"`.
    pub name: String,
    /// Its unit, e.g. `"m"`; `"0/1"` for a success flag, empty for a plain count.
    pub unit: String,
}

impl Metric {
    /// A metric named `name` in `unit`.
    pub fn new(name: impl Into<String>, unit: impl Into<String>) -> Self {
        Metric {
            name: name.into(),
            unit: unit.into(),
        }
    }
}

/// A run's secondary task metrics, from its greedy evaluation episodes.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Secondary {
    /// Agent steps in contact with a wall or obstacle, per evaluation episode (mean). Lower is better.
    pub collisions_per_episode: f64,
    /// Whether the task has a block to deliver (then deliveries are a secondary metric of every cell of
    /// the task; so they are too when any run of the task delivered).
    pub can_deliver: bool,
    /// The step at which each evaluation episode delivered the block (`None`: not delivered).
    pub steps_to_deliver: Vec<Option<u32>>,
    /// The task's own secondary metric, for a task that declares one (explore: the distance without
    /// collision, m), and its mean over the evaluation episodes (higher is better).
    pub task_metric: Option<(Metric, f64)>,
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
        if run.metric.name.trim().is_empty() {
            return Err(invalid(run, "metric.name", "is empty".to_string()));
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
        if first.metric != run.metric {
            return Err(invalid(
                run,
                "metric",
                format!(
                    "\"{}\" ({}) differs from \"{}\" ({}) of run {}/{}/seed {} of the same task",
                    run.metric.name,
                    run.metric.unit,
                    first.metric.name,
                    first.metric.unit,
                    first.task,
                    first.reward,
                    first.seed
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

/// A metric for people: underscores become spaces, and the unit, unless the metric is a 0/1 flag or a
/// plain count, `("distance_without_collision", "m")` -> `("distance without collision", Some("m"))`.
pub(crate) fn metric_label(metric: &Metric) -> (String, Option<&str>) {
    let unit = Some(metric.unit.as_str()).filter(|u| !u.is_empty() && *u != "0/1");
    (metric.name.replace('_', " "), unit)
}

/// A metric's table heading: its label with the unit in brackets, `distance without collision (m)`.
pub(crate) fn metric_heading(metric: &Metric) -> String {
    match metric_label(metric) {
        (label, Some(unit)) => format!("{label} ({unit})"),
        (label, None) => label,
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    pub(crate) fn run(task: &str, reward: &str, seed: u64, final_metric: f64) -> RunSeries {
        RunSeries {
            task: task.into(),
            reward: reward.into(),
            seed,
            metric: Metric::new("food_collected", "blocks"),
            per_episode: vec![0.0, 1.0, final_metric],
            final_metric,
            secondary: Secondary::default(),
            time: None,
            max_q: Vec::new(),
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
        other.metric = Metric::new("collisions", "");
        assert_eq!(
            err(vec![run("avoid", "observation", 3, 1.0), other]),
            "run avoid/ground_truth/seed 1: field `metric`: \"collisions\" () differs from \
             \"food_collected\" (blocks) of run avoid/observation/seed 3 of the same task"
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
        let label = |name: &str, unit: &str| {
            let metric = Metric::new(name, unit);
            let (text, unit) = metric_label(&metric);
            (text, unit.map(str::to_string))
        };
        assert_eq!(
            label("distance_without_collision", "m"),
            ("distance without collision".into(), Some("m".into()))
        );
        assert_eq!(
            label("steps_to_deliver", "steps"),
            ("steps to deliver".into(), Some("steps".into()))
        );
        assert_eq!(
            label("food_collected", "blocks"),
            ("food collected".into(), Some("blocks".into()))
        );
        assert_eq!(
            label("delivered", "0/1"),
            ("delivered".into(), None),
            "a flag has no unit"
        );
        assert_eq!(label("collisions", ""), ("collisions".into(), None));
    }
}
