//! Seed 000: competing rewards combined in one state or split over two (`robobo-lab repro seed000`).
//!
//! Per design (the three machines of `scenarios/rewards/grasp/`) and trial, the tabular learner
//! ([`agent::explore`] then [`agent::policy_iteration`]) practises the grasp task
//! (`scenarios/tasks/grasp.ron`) with uniformly random actions for a fixed budget of robot time (the
//! seed's 3 minutes), where every step costs its physical seconds plus the reward's computation time
//! (the combined reward's two threshold tests cost more than one split phase's one: [`Seed000Options`]),
//! so a costlier reward buys fewer practice attempts. Then an exploitation run: the greedy policy tries
//! until the object is picked up intact (at most [`Seed000Options::exploitation_attempts`]); the trial's
//! learned pick-up time is the robot time until then, failed attempts included. Per design: mean and
//! variance; per pair: Welch's t test (99%) and the F test on the variances (98%), as the seed reports
//! them. And the seed's complexity argument, measured ([`complexity`]).
//!
//! A budget sweep repeats the designs at several budgets, with the combined reward's own cost and with
//! a cost equal to a split phase's, which separates the two factors the seed names (fewer attempts, the
//! reward's shape).
//!
//! Outputs under `--out`: `trials.csv`, `summary.csv`, `tests.csv`, `sweep.csv`, `complexity.csv`,
//! `seed000.md`, `pickup_times.png`, `complexity.png`.

use plotters::prelude::*;
use robobo_report::{FONT_FAMILY as FAMILY, PlotArea, draw_legend, render_png};

use super::complexity::ComplexityRow;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use reward_fsm::Machine;
use robobo_sim::{GraspOutcome, GraspTask};

use super::complexity;
use super::stats;
use super::{GraspMdp, play};
use crate::error::{ReproError, table_head};
use crate::outputs::Outputs;

/// One reward design: a machine file and the computation time its reward costs per step.
#[derive(Debug, Clone, PartialEq)]
pub struct Design {
    /// The design's name in tables (the file stem).
    pub name: String,
    /// The machine file, relative to the scenarios root.
    pub machine: PathBuf,
    /// Seconds of robot time one reward evaluation costs.
    pub reward_seconds: f64,
}

/// The study's settings; `Default` is what `robobo-lab repro seed000` runs.
#[derive(Debug, Clone, PartialEq)]
pub struct Seed000Options {
    /// Trials per design. Default 12 (the seed's).
    pub trials: usize,
    /// The output directory. Default `runs/seed000`.
    pub out: PathBuf,
    /// The scenarios root. Default `scenarios`.
    pub scenarios: PathBuf,
    /// The study's seed. Default 0.
    pub seed: u64,
    /// Practice budget per trial, in seconds of robot time. Default 180 (the seed's 3 minutes).
    pub budget_seconds: f64,
    /// The learner's discount. Default 0.95.
    pub gamma: f64,
    /// The designs. Default: combined (0.4 s per reward evaluation: two threshold tests), and the two
    /// split designs (0.2 s: one test per phase). A model of the seed's NXT brick, where the combined
    /// reward "takes slightly longer to compute".
    pub designs: Vec<Design>,
    /// Greedy attempts allowed in the exploitation run. Default 5.
    pub exploitation_attempts: usize,
    /// State counts N of the complexity measurement. Default [`complexity::DEFAULT_SIZES`].
    pub complexity_sizes: Vec<usize>,
    /// Timings per median in the complexity measurement. Default 31.
    pub complexity_repeats: usize,
    /// Practice budgets (s) of the sweep: each is run twice, with the designs' own reward costs and with
    /// the first design's cost set to the second's (equal costs, only the reward's shape differs).
    /// Default 60, 120, 180.
    pub sweep_budgets: Vec<f64>,
}

impl Default for Seed000Options {
    fn default() -> Self {
        let design = |name: &str, reward_seconds| Design {
            name: name.to_string(),
            machine: PathBuf::from(format!("rewards/grasp/{name}.ron")),
            reward_seconds,
        };
        Seed000Options {
            trials: 12,
            out: PathBuf::from("runs/seed000"),
            scenarios: PathBuf::from("scenarios"),
            seed: 0,
            budget_seconds: 180.0,
            gamma: 0.95,
            designs: vec![
                design("combined", 0.4),
                design("split_pickup_first", 0.2),
                design("split_not_crushed_first", 0.2),
            ],
            exploitation_attempts: 5,
            complexity_sizes: complexity::DEFAULT_SIZES.to_vec(),
            complexity_repeats: 31,
            sweep_budgets: vec![60.0, 120.0, 180.0],
        }
    }
}

/// One trial of one design.
#[derive(Debug, Clone, PartialEq)]
pub struct TrialResult {
    /// The design.
    pub design: String,
    /// The trial index.
    pub trial: usize,
    /// Practice attempts finished within the budget.
    pub practice_attempts: u64,
    /// Steps taken while practising.
    pub practice_steps: u64,
    /// States of the learner's model (grasp states x phases).
    pub states: usize,
    /// Policy evaluations until stable.
    pub iterations: usize,
    /// The learned pressure level.
    pub pressure: usize,
    /// The learned speed level (in the state the learned pressure leads to).
    pub speed: Option<usize>,
    /// How the first greedy attempt went.
    pub first_outcome: Option<GraspOutcome>,
    /// Greedy attempts until the object was up intact (or all of them).
    pub exploitation_attempts: usize,
    /// Whether the object was ever picked up intact.
    pub succeeded: bool,
    /// The learned pick-up time: robot seconds until the object was up intact, failed attempts
    /// (close, lift and return) included; all attempts' time when none succeeded.
    pub pickup_seconds: f64,
}

/// A design's figures.
#[derive(Debug, Clone, PartialEq)]
pub struct DesignSummary {
    /// The design.
    pub design: String,
    /// Trials.
    pub trials: usize,
    /// Trials that picked the object up intact.
    pub successes: usize,
    /// Mean learned pick-up time (s).
    pub mean: f64,
    /// Its sample variance (s^2).
    pub variance: f64,
    /// Fastest trial (s).
    pub min: f64,
    /// Slowest trial (s).
    pub max: f64,
    /// Mean practice attempts per trial.
    pub mean_attempts: f64,
}

/// The tests on one pair of designs.
#[derive(Debug, Clone, PartialEq)]
pub struct Comparison {
    /// The first design (the numerator of F).
    pub a: String,
    /// The second.
    pub b: String,
    /// Welch's t test of the means.
    pub t: stats::TestResult,
    /// The F test of the variances, `var(a) / var(b)`.
    pub f: stats::TestResult,
}

/// One setting of the budget sweep: the first design against each other one.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepRow {
    /// The practice budget (s).
    pub budget_seconds: f64,
    /// The first design's reward cost per step (s) in this setting.
    pub first_reward_seconds: f64,
    /// Per design: mean practice attempts, mean and variance of the learned pick-up time.
    pub designs: Vec<DesignSummary>,
    /// The first design against each other one.
    pub comparisons: Vec<Comparison>,
}

/// Everything the study measured.
#[derive(Debug, Clone, PartialEq)]
pub struct Seed000Report {
    /// Every trial.
    pub trials: Vec<TrialResult>,
    /// Per design.
    pub designs: Vec<DesignSummary>,
    /// Per pair of designs.
    pub comparisons: Vec<Comparison>,
    /// The budget sweep.
    pub sweep: Vec<SweepRow>,
    /// The complexity table.
    pub complexity: Vec<complexity::ComplexityRow>,
    /// The files written.
    pub files: Vec<PathBuf>,
}

/// The evaluation seeds' base: the exploitation attempts of trial t use `EVAL_SEED_BASE + 100 t + k`.
pub const EVAL_SEED_BASE: u64 = 1_000_000;

fn bad(message: String) -> ReproError {
    ReproError::Options(message)
}

/// Runs one trial: practice, policy iteration, exploitation.
pub fn run_trial(
    task: &GraspTask,
    machine: &Machine,
    design: &Design,
    options: &Seed000Options,
    trial: usize,
) -> Result<TrialResult, ReproError> {
    let mut mdp = GraspMdp::new(task, machine, options.gamma, design.reward_seconds)?;
    let learner_seed = options.seed.wrapping_mul(1_000_003).wrapping_add(trial as u64);
    let practice = agent::explore(
        &mut mdp,
        agent::Budget::Cost(options.budget_seconds),
        learner_seed,
    )?;
    let states = practice.model.num_states();
    let policy = agent::policy_iteration(&practice.model, options.gamma, 10 * states + 10)?;
    let mut spent = 0.0;
    let mut first_outcome = None;
    let (mut pressure, mut speed) = (0, None);
    let mut attempts = 0;
    let mut succeeded = false;
    for k in 0..options.exploitation_attempts {
        let seed = EVAL_SEED_BASE + 100 * trial as u64 + k as u64;
        let attempt = play(&mut mdp, seed, |s| policy.action(s))?;
        attempts += 1;
        if k == 0 {
            first_outcome = attempt.outcome;
            pressure = attempt.pressure;
            speed = attempt.speed;
        }
        if attempt.outcome == Some(GraspOutcome::Lifted) {
            spent += attempt.pickup_seconds;
            succeeded = true;
            break;
        }
        spent += attempt.total_seconds;
    }
    Ok(TrialResult {
        design: design.name.clone(),
        trial,
        practice_attempts: practice.episodes,
        practice_steps: practice.steps,
        states,
        iterations: policy.iterations,
        pressure,
        speed,
        first_outcome,
        exploitation_attempts: attempts,
        succeeded,
        pickup_seconds: spent,
    })
}

/// Runs the whole study and writes its files into `options.out`.
pub fn run_seed000(options: &Seed000Options) -> Result<Seed000Report, ReproError> {
    if options.trials < 2 {
        return Err(bad(format!(
            "--trials must be at least 2 for a variance (got {})",
            options.trials
        )));
    }
    if !(options.budget_seconds.is_finite() && options.budget_seconds > 0.0) {
        return Err(bad(format!(
            "the budget must be positive (got {})",
            options.budget_seconds
        )));
    }
    if options.exploitation_attempts == 0 || options.designs.is_empty() {
        return Err(bad("at least one design and one exploitation attempt".into()));
    }
    let task = GraspTask::from_path(options.scenarios.join("tasks/grasp.ron"))?;
    let machines = options
        .designs
        .iter()
        .map(|d| Machine::from_path(options.scenarios.join(&d.machine)))
        .collect::<Result<Vec<_>, _>>()?;
    let (trials, designs, comparisons) = run_designs(&task, &machines, options)?;
    let mut sweep = Vec::new();
    for &budget_seconds in &options.sweep_budgets {
        let own = options.designs[0].reward_seconds;
        let equal = options.designs.get(1).map_or(own, |d| d.reward_seconds);
        let mut costs = vec![own];
        if equal != own {
            costs.push(equal);
        }
        for first_reward_seconds in costs {
            let mut setting = Seed000Options {
                budget_seconds,
                ..options.clone()
            };
            setting.designs[0].reward_seconds = first_reward_seconds;
            let (_, designs, comparisons) = run_designs(&task, &machines, &setting)?;
            sweep.push(SweepRow {
                budget_seconds,
                first_reward_seconds,
                designs,
                comparisons: comparisons
                    .into_iter()
                    .filter(|c| c.a == options.designs[0].name)
                    .collect(),
            });
        }
    }
    let complexity = complexity::measure(
        &task,
        &machines[0],
        &options.complexity_sizes,
        options.complexity_repeats,
    )?;
    let mut report = Seed000Report {
        trials,
        designs,
        comparisons,
        sweep,
        complexity,
        files: Vec::new(),
    };
    report.files = write_outputs(&options.out, &report, options)?;
    Ok(report)
}

type DesignsRun = (Vec<TrialResult>, Vec<DesignSummary>, Vec<Comparison>);

/// Every trial of every design, their summaries and the tests on every pair.
fn run_designs(
    task: &GraspTask,
    machines: &[Machine],
    options: &Seed000Options,
) -> Result<DesignsRun, ReproError> {
    let mut trials = Vec::new();
    for (design, machine) in options.designs.iter().zip(machines) {
        for trial in 0..options.trials {
            trials.push(run_trial(task, machine, design, options, trial)?);
        }
    }
    let designs: Vec<DesignSummary> = options
        .designs
        .iter()
        .map(|d| summarise(&d.name, &trials))
        .collect();
    let times = |name: &str| -> Vec<f64> {
        trials
            .iter()
            .filter(|t| t.design == name)
            .map(|t| t.pickup_seconds)
            .collect()
    };
    let mut comparisons = Vec::new();
    for (i, a) in options.designs.iter().enumerate() {
        for b in &options.designs[i + 1..] {
            let (xa, xb) = (times(&a.name), times(&b.name));
            comparisons.push(Comparison {
                a: a.name.clone(),
                b: b.name.clone(),
                t: stats::welch_t(&xa, &xb),
                f: stats::f_test(&xa, &xb),
            });
        }
    }
    Ok((trials, designs, comparisons))
}

fn summarise(name: &str, trials: &[TrialResult]) -> DesignSummary {
    let mine: Vec<&TrialResult> = trials.iter().filter(|t| t.design == name).collect();
    let times: Vec<f64> = mine.iter().map(|t| t.pickup_seconds).collect();
    DesignSummary {
        design: name.to_string(),
        trials: mine.len(),
        successes: mine.iter().filter(|t| t.succeeded).count(),
        mean: stats::mean(&times),
        variance: stats::variance(&times),
        min: times.iter().copied().fold(f64::INFINITY, f64::min),
        max: times.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        mean_attempts: mine.iter().map(|t| t.practice_attempts as f64).sum::<f64>() / mine.len() as f64,
    }
}

fn outcome_name(outcome: Option<GraspOutcome>) -> &'static str {
    match outcome {
        Some(GraspOutcome::Lifted) => "lifted",
        Some(GraspOutcome::Dropped) => "dropped",
        Some(GraspOutcome::Crushed) => "crushed",
        None => "none",
    }
}

/// `value` with `digits` decimals, as the study's CSV files print their measurements.
fn fixed(value: f64, digits: usize) -> String {
    format!("{value:.digits$}")
}

/// `rows` as the text of a CSV file, through the csv crate ([`robobo_report::csv_bytes`]).
/// A row of `trials.csv`: one trial of one design.
#[derive(serde::Serialize)]
struct TrialRow<'a> {
    design: &'a str,
    trial: usize,
    practice_attempts: u64,
    practice_steps: u64,
    states: usize,
    iterations: usize,
    pressure: usize,
    speed: String,
    first_outcome: &'static str,
    exploitation_attempts: usize,
    succeeded: bool,
    pickup_seconds: String,
}

fn trial_rows(report: &Seed000Report) -> Vec<TrialRow<'_>> {
    (report.trials.iter())
        .map(|t| TrialRow {
            design: &t.design,
            trial: t.trial,
            practice_attempts: t.practice_attempts,
            practice_steps: t.practice_steps,
            states: t.states,
            iterations: t.iterations,
            pressure: t.pressure,
            speed: t.speed.map_or(String::new(), |s| s.to_string()),
            first_outcome: outcome_name(t.first_outcome),
            exploitation_attempts: t.exploitation_attempts,
            succeeded: t.succeeded,
            pickup_seconds: fixed(t.pickup_seconds, 4),
        })
        .collect()
}

/// A row of `summary.csv`: one design over its trials.
#[derive(serde::Serialize)]
struct DesignRow<'a> {
    design: &'a str,
    trials: usize,
    successes: usize,
    mean_seconds: String,
    variance: String,
    min_seconds: String,
    max_seconds: String,
    mean_practice_attempts: String,
}

fn design_rows(report: &Seed000Report) -> Vec<DesignRow<'_>> {
    (report.designs.iter())
        .map(|d| DesignRow {
            design: &d.design,
            trials: d.trials,
            successes: d.successes,
            mean_seconds: fixed(d.mean, 4),
            variance: fixed(d.variance, 4),
            min_seconds: fixed(d.min, 4),
            max_seconds: fixed(d.max, 4),
            mean_practice_attempts: fixed(d.mean_attempts, 2),
        })
        .collect()
}

/// A row of `tests.csv`: the t and F tests of one pair of designs.
#[derive(serde::Serialize)]
struct TestRow<'a> {
    a: &'a str,
    b: &'a str,
    t: String,
    t_df: String,
    t_p: String,
    means_differ_99: bool,
    f: String,
    f_p: String,
    variances_differ_98: bool,
}

fn test_rows(report: &Seed000Report) -> Vec<TestRow<'_>> {
    (report.comparisons.iter())
        .map(|c| TestRow {
            a: &c.a,
            b: &c.b,
            t: fixed(c.t.statistic, 4),
            t_df: fixed(c.t.df1, 2),
            t_p: fixed(c.t.p_value, 4),
            means_differ_99: c.t.significant(0.99),
            f: fixed(c.f.statistic, 4),
            f_p: fixed(c.f.p_value, 4),
            variances_differ_98: c.f.significant(0.98),
        })
        .collect()
}

/// A row of `sweep.csv`: one pair of designs at one practice budget.
#[derive(serde::Serialize)]
struct SweepCsvRow<'a> {
    budget_seconds: String,
    first_reward_seconds: String,
    a: &'a str,
    b: &'a str,
    attempts_a: String,
    attempts_b: String,
    mean_a: String,
    mean_b: String,
    var_a: String,
    var_b: String,
    t_p: String,
    f: String,
    f_p: String,
}

fn sweep_rows(report: &Seed000Report) -> Vec<SweepCsvRow<'_>> {
    let mut rows = Vec::new();
    for row in &report.sweep {
        for c in &row.comparisons {
            let find = |name: &str| row.designs.iter().find(|d| d.design == name);
            if let (Some(a), Some(b)) = (find(&c.a), find(&c.b)) {
                rows.push(SweepCsvRow {
                    budget_seconds: row.budget_seconds.to_string(),
                    first_reward_seconds: row.first_reward_seconds.to_string(),
                    a: &c.a,
                    b: &c.b,
                    attempts_a: fixed(a.mean_attempts, 2),
                    attempts_b: fixed(b.mean_attempts, 2),
                    mean_a: fixed(a.mean, 4),
                    mean_b: fixed(b.mean, 4),
                    var_a: fixed(a.variance, 4),
                    var_b: fixed(b.variance, 4),
                    t_p: fixed(c.t.p_value, 4),
                    f: fixed(c.f.statistic, 4),
                    f_p: fixed(c.f.p_value, 4),
                });
            }
        }
    }
    rows
}

/// A row of `complexity.csv`: the measured costs at one problem size, in nanoseconds.
#[derive(serde::Serialize)]
struct ComplexityCsvRow {
    n: usize,
    solve_n_ns: String,
    solve_n1_ns: String,
    split_cost_ns: String,
    reward_once_ns: String,
    reward_n_visits_ns: String,
    reward_quadratic_ns: String,
    reward_cubic_ns: String,
}

fn complexity_rows(report: &Seed000Report) -> Vec<ComplexityCsvRow> {
    (report.complexity.iter())
        .map(|r| ComplexityCsvRow {
            n: r.n,
            solve_n_ns: fixed(r.solve_n, 1),
            solve_n1_ns: fixed(r.solve_n1, 1),
            split_cost_ns: fixed(r.split_cost, 1),
            reward_once_ns: fixed(r.reward_once, 1),
            reward_n_visits_ns: fixed(r.reward_n_visits, 1),
            reward_quadratic_ns: fixed(r.reward_quadratic, 1),
            reward_cubic_ns: fixed(r.reward_cubic, 1),
        })
        .collect()
}

fn write_outputs(
    out: &Path,
    report: &Seed000Report,
    options: &Seed000Options,
) -> Result<Vec<PathBuf>, ReproError> {
    let mut files = Outputs::new(out)?;
    files.csv("trials.csv", &trial_rows(report))?;
    files.csv("summary.csv", &design_rows(report))?;
    files.csv("tests.csv", &test_rows(report))?;
    files.csv("sweep.csv", &sweep_rows(report))?;
    files.csv("complexity.csv", &complexity_rows(report))?;
    files.write("seed000.md", markdown(report, options).as_bytes())?;
    plot_pickup_times(&files.add("pickup_times.png"), &report.trials, &options.designs)?;
    plot_complexity(&files.add("complexity.png"), &report.complexity)?;
    Ok(files.into_files())
}

/// The Markdown report: the tables and the seed's figures beside them.
pub fn markdown(report: &Seed000Report, options: &Seed000Options) -> String {
    let mut md = String::new();
    let _ = writeln!(md, "# Seed 000: combined or split rewards\n");
    let _ = writeln!(
        md,
        "{} trials per design, {} s of robot time to practise per trial, gamma {}, study seed {}.\n",
        options.trials, options.budget_seconds, options.gamma, options.seed
    );
    let _ = writeln!(md, "## Learned pick-up time per design\n");
    table_head(
        &mut md,
        "design | reward s/step | trials | intact | mean (s) | variance (s^2) | min (s) | max (s) | practice attempts",
    );
    for (d, design) in report.designs.iter().zip(&options.designs) {
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {:.3} | {:.4} | {:.3} | {:.3} | {:.1} |",
            d.design,
            design.reward_seconds,
            d.trials,
            d.successes,
            d.mean,
            d.variance,
            d.min,
            d.max,
            d.mean_attempts
        );
    }
    let _ = writeln!(
        md,
        "\n## Tests (seed: equal means at 99%; F = 4.6 and 25.3, variances differ at 98%)\n"
    );
    table_head(
        &mut md,
        "a | b | Welch t | p | means differ (99%) | F = var(a)/var(b) | p | variances differ (98%)",
    );
    for c in &report.comparisons {
        let _ = writeln!(
            md,
            "| {} | {} | {:.3} | {:.4} | {} | {:.3} | {:.4} | {} |",
            c.a,
            c.b,
            c.t.statistic,
            c.t.p_value,
            if c.t.significant(0.99) { "yes" } else { "no" },
            c.f.statistic,
            c.f.p_value,
            if c.f.significant(0.98) { "yes" } else { "no" }
        );
    }
    let _ = writeln!(
        md,
        "\n## Budget sweep: the first design against the others, with its own reward cost and an equal one\n"
    );
    table_head(
        &mut md,
        &format!(
            "budget (s) | {} reward s/step | against | practice attempts | variances | F (p) | Welch p",
            options.designs[0].name
        ),
    );
    for row in &report.sweep {
        for c in &row.comparisons {
            let find = |name: &str| row.designs.iter().find(|d| d.design == name);
            if let (Some(a), Some(b)) = (find(&c.a), find(&c.b)) {
                let _ = writeln!(
                    md,
                    "| {} | {} | {} | {:.1} / {:.1} | {:.4} / {:.4} | {:.3} ({:.4}) | {:.4} |",
                    row.budget_seconds,
                    row.first_reward_seconds,
                    c.b,
                    a.mean_attempts,
                    b.mean_attempts,
                    a.variance,
                    b.variance,
                    c.f.statistic,
                    c.f.p_value,
                    c.t.p_value
                );
            }
        }
    }
    let _ = writeln!(
        md,
        "\n## Complexity: the split's extra state against the combined reward's cost (ns)\n"
    );
    table_head(
        &mut md,
        "N | solve N | solve N+1 | split cost | reward x1 | reward x N visits | reward + N^2 | reward + N^3",
    );
    for r in &report.complexity {
        let _ = writeln!(
            md,
            "| {} | {:.0} | {:.0} | {:.0} | {:.0} | {:.0} | {:.0} | {:.0} |",
            r.n,
            r.solve_n,
            r.solve_n1,
            r.split_cost,
            r.reward_once,
            r.reward_n_visits,
            r.reward_quadratic,
            r.reward_cubic
        );
    }
    let cheaper = |label: &str, cost: fn(&complexity::ComplexityRow) -> f64| {
        let at = complexity::combined_cheaper_at(&report.complexity, cost);
        let list: Vec<String> = at.iter().map(usize::to_string).collect();
        format!(
            "- {label}: the combined state is cheaper than the split at N = {}\n",
            if list.is_empty() {
                "(none measured)".to_string()
            } else {
                list.join(", ")
            }
        )
    };
    md.push_str("\nWhere a combined reward beats splitting its state (its cost per estimate below solve(N+1) - solve(N)):\n\n");
    md.push_str(&cheaper("combined reward, one visit per estimate", |r| {
        r.reward_once
    }));
    md.push_str(&cheaper("combined reward, N visits per estimate", |r| {
        r.reward_n_visits
    }));
    md.push_str(&cheaper("a reward doing N^2 extra multiply-adds", |r| {
        r.reward_quadratic
    }));
    md.push_str(&cheaper("a reward doing N^3 extra multiply-adds", |r| {
        r.reward_cubic
    }));
    md.push_str("\nPlots: `pickup_times.png` (the seed's Figure 6), `complexity.png`.\n");
    md
}

// The two plots: the learned pick-up time of every trial per design (the seed's Figure 6), and the
// complexity crossover (log-log), drawn with plotters and the report's embedded font.

/// A cost read from a complexity row.
type RowCost = fn(&ComplexityRow) -> f64;

const COLOURS: [RGBColor; 4] = [
    RGBColor(214, 39, 40),
    RGBColor(31, 119, 180),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
];

/// The learned pick-up time per trial, one series of points per design.
fn plot_pickup_times(path: &Path, trials: &[TrialResult], designs: &[Design]) -> Result<(), ReproError> {
    let n = trials.iter().map(|t| t.trial + 1).max().unwrap_or(1);
    let top = trials.iter().map(|t| t.pickup_seconds).fold(1.0, f64::max) * 1.1;
    Ok(render_png(path, (1000, 600), |root: &PlotArea<'_>| {
        root.fill(&WHITE)?;
        let mut chart = ChartBuilder::on(root)
            .caption("Seed 000: time of the learned pick-up per trial", (FAMILY, 26))
            .margin(16)
            .margin_right(32)
            .x_label_area_size(52)
            .y_label_area_size(78)
            .build_cartesian_2d(-0.5..(n as f64 - 0.5), 0.0..top)?;
        chart
            .configure_mesh()
            .x_desc("trial")
            .y_desc("pick-up time (s), failed attempts included")
            .x_label_formatter(&|x| format!("{}", x.round() as i64 + 1))
            .axis_desc_style((FAMILY, 18))
            .label_style((FAMILY, 15))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()?;
        for (i, design) in designs.iter().enumerate() {
            let c = COLOURS[i % COLOURS.len()];
            let offset = (i as f64 - (designs.len() as f64 - 1.0) / 2.0) * 0.12;
            let points: Vec<(f64, f64)> = trials
                .iter()
                .filter(|t| t.design == design.name)
                .map(|t| (t.trial as f64 + offset, t.pickup_seconds))
                .collect();
            chart
                .draw_series(points.iter().map(|&p| Circle::new(p, 6, c.filled())))?
                .label(design.name.clone())
                .legend(move |(x, y)| Circle::new((x + 10, y), 6, c.filled()));
        }
        draw_legend(&mut chart, SeriesLabelPosition::LowerRight)
    })?)
}

/// The split's extra cost `solve(N+1) - solve(N)` against the reward costs per estimate, log-log.
fn plot_complexity(path: &Path, rows: &[ComplexityRow]) -> Result<(), ReproError> {
    let positive = |v: f64| v.max(1.0);
    let series: [(&str, RowCost); 5] = [
        ("split: solve(N+1) - solve(N)", |r| r.split_cost),
        ("combined reward, 1 visit", |r| r.reward_once),
        ("combined reward, N visits", |r| r.reward_n_visits),
        ("reward + N^2 work", |r| r.reward_quadratic),
        ("reward + N^3 work", |r| r.reward_cubic),
    ];
    let x0 = rows
        .iter()
        .map(|r| r.n as f64)
        .fold(f64::INFINITY, f64::min)
        .min(1e9);
    let x1 = rows.iter().map(|r| r.n as f64).fold(1.0, f64::max);
    let y1 = rows
        .iter()
        .flat_map(|r| series.iter().map(move |(_, f)| positive(f(r))))
        .fold(10.0, f64::max)
        * 2.0;
    Ok(render_png(path, (1000, 600), |root: &PlotArea<'_>| {
        root.fill(&WHITE)?;
        let mut chart = ChartBuilder::on(root)
            .caption("Seed 000: one more state or a costlier reward?", (FAMILY, 26))
            .margin(16)
            .margin_right(32)
            .x_label_area_size(52)
            .y_label_area_size(90)
            .build_cartesian_2d((x0.max(1.0)..x1 * 1.1).log_scale(), (1.0..y1).log_scale())?;
        chart
            .configure_mesh()
            .x_desc("states N")
            .y_desc("nanoseconds per sampling estimate")
            .x_label_formatter(&|x| format!("{x:.0}"))
            .y_label_formatter(&|y| format!("{y:.0}"))
            .axis_desc_style((FAMILY, 18))
            .label_style((FAMILY, 15))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()?;
        for (i, (label, f)) in series.iter().enumerate() {
            let c = if i == 0 {
                BLACK
            } else {
                COLOURS[(i - 1) % COLOURS.len()]
            };
            let width = if i == 0 { 4 } else { 2 };
            chart
                .draw_series(LineSeries::new(
                    rows.iter().map(|r| (r.n as f64, positive(f(r)))),
                    c.stroke_width(width),
                ))?
                .label(*label)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], c.stroke_width(width)));
            chart.draw_series(
                rows.iter()
                    .map(|r| Circle::new((r.n as f64, positive(f(r))), 4, c.filled())),
            )?;
        }
        draw_legend(&mut chart, SeriesLabelPosition::UpperLeft)
    })?)
}
