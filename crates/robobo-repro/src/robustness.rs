//! The robustness study, in the pseudo-reality protocol (Ligot and Birattari 2019: design on one model,
//! evaluate on perturbed models around it): policies trained on the nominal simulated robot and policies
//! trained with domain randomization (`scenarios/grids/robustness/{nominal,randomized}.ron`, both on the
//! deployable observation that the exported runner computes), each evaluated greedily on robots that
//! differ from the nominal one by one perturbation at a time, inside and outside the randomized training
//! ranges. Everything is judged on the task metric and collisions, never on the reward.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use crate::outputs::{Outputs, thread_pool};
use plotters::prelude::*;
use rayon::prelude::*;
use reward_fsm::Machine;
use robobo_compose::{Kind, Scenarios, ShapedTask};
use robobo_report::{FONT_FAMILY, PlotArea, bootstrap_mean_ci, render_png};
use robobo_runner::{
    self as grid, CodeVersion, EVAL_SEED_BASE, Error, GridOptions, Preset, Result, Shard, load_trained,
    run_dir,
};
use robobo_sim::Randomization;
use serde::Serialize;

/// The study's two training presets, by name under `scenarios/grids/`.
pub const VARIANTS: [(&str, &str); 2] = [
    ("nominal", "robustness/nominal"),
    ("randomized", "robustness/randomized"),
];

/// The evaluation episodes' seeds start here: held out from training, the grid's own evaluation
/// (`EVAL_SEED_BASE + k`) and `robobo-lab eval` (`EVAL_SEED_BASE + 500_000 + k`).
pub const EVAL_SEED_OFFSET: u64 = 700_000;

/// One evaluation robot: the nominal one changed in one way.
#[derive(Debug, Clone, PartialEq)]
pub struct Perturbation {
    /// What is changed: `nominal`, `ir_gain`, `ir_noise`, `dead_sensor`, `motor_ratio`, `latency`,
    /// `ir_curve`.
    pub kind: &'static str,
    /// How much, in the kind's unit (the nominal robot's value is the kind's size of the nominal one).
    pub size: f64,
    /// Whether the randomized policies met this value in training.
    pub inside_training: bool,
    /// The robot, as a task's `randomize`.
    pub randomize: Randomization,
}

/// A lookup-table IR model unlike the simulator's power law: readings grow linearly near nothing and
/// saturate near a surface, as a reflected-intensity sensor's do (Jakobi 1995, Miglino 1995 sampled real
/// sensors into such tables).
pub const SATURATING_IR_TABLE: [(f64, f64); 7] = [
    (0.0, 0.0),
    (10.0, 10.0),
    (50.0, 45.0),
    (100.0, 80.0),
    (300.0, 180.0),
    (1000.0, 350.0),
    (5000.0, 600.0),
];

/// The perturbations every policy is evaluated on, the nominal robot first; each kind's sizes include
/// values inside the randomized training ranges (`randomized.ron`) and beyond them.
pub fn perturbations() -> Vec<Perturbation> {
    let base = Randomization::default;
    let mut out = vec![Perturbation {
        kind: "nominal",
        size: 0.0,
        inside_training: true,
        randomize: base(),
    }];
    let mut add = |kind, size, inside_training, randomize| {
        out.push(Perturbation {
            kind,
            size,
            inside_training,
            randomize,
        });
    };
    for gain in [0.5, 0.7, 1.4, 2.0] {
        add(
            "ir_gain",
            gain,
            (0.7..=1.4).contains(&gain),
            Randomization {
                ir_gain: (gain, gain),
                ..base()
            },
        );
    }
    for noise in [1.0, 3.0, 6.0] {
        add(
            "ir_noise",
            noise,
            noise <= 1.0,
            Randomization {
                ir_noise: noise,
                ..base()
            },
        );
    }
    add(
        "dead_sensor",
        1.0,
        true,
        Randomization {
            dead_sensor: 1.0,
            ..base()
        },
    );
    for ratio in [0.8, 0.9, 1.1, 1.2] {
        let inside = (0.9..=1.1).contains(&ratio);
        add(
            "motor_ratio",
            ratio,
            inside,
            Randomization {
                motor_ratio: (ratio, ratio),
                ..base()
            },
        );
    }
    for latency in [1, 2] {
        add(
            "latency",
            f64::from(latency),
            latency <= 1,
            Randomization {
                latency: (latency, latency),
                ..base()
            },
        );
    }
    let table = Some(SATURATING_IR_TABLE.to_vec());
    add(
        "ir_curve",
        1.0,
        false,
        Randomization {
            ir_curve: table,
            ..base()
        },
    );
    out
}

/// The perturbation kinds in plot order, with the nominal robot's size on each kind's axis and the axis.
const KINDS: [(&str, f64, &str); 6] = [
    ("ir_gain", 1.0, "IR gain (x)"),
    ("ir_noise", 0.0, "IR noise (std, units)"),
    ("dead_sensor", 0.0, "dead sensors"),
    ("motor_ratio", 1.0, "right / left motor"),
    ("latency", 0.0, "latency (steps)"),
    ("ir_curve", 0.0, "IR model (0 power law, 1 table)"),
];

/// `robobo-lab repro robustness` options.
#[derive(Debug, Clone, clap::Args)]
pub struct RobustnessArgs {
    /// Seeds per cell and variant.
    #[arg(long, default_value_t = 5)]
    pub seeds: u64,
    /// Training episodes per run.
    #[arg(long, default_value_t = 200)]
    pub episodes: u32,
    /// Greedy evaluation episodes per policy and perturbation.
    #[arg(long, default_value_t = 10)]
    pub eval_episodes: u32,
    /// Worker threads, one run (or one policy's evaluation) each.
    #[arg(long, default_value_t = 2)]
    pub jobs: usize,
    /// The output directory: the two grids in `nominal/` and `randomized/`, the study's files beside them.
    #[arg(long, default_value = "runs/robustness")]
    pub out: PathBuf,
    /// Where `grids/robustness/*.ron` and the tasks and machines they name are (else the built-in ones).
    #[arg(long, default_value = "scenarios")]
    pub scenarios: PathBuf,
    /// Delete earlier grids in `--out` and train again (by default finished runs of the same configuration
    /// are kept, so an interrupted study continues, and a study over grids run elsewhere, e.g. by
    /// `robobo-lab slurm robustness/randomized`, only evaluates).
    #[arg(long)]
    pub overwrite: bool,
}

/// One policy on one perturbed robot: the mean over the evaluation episodes.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EvalRow {
    /// The task.
    pub task: String,
    /// The reward variant.
    pub reward: String,
    /// `nominal` or `randomized` training.
    pub variant: &'static str,
    /// The run's seed.
    pub seed: u64,
    /// The perturbation's kind.
    pub perturbation: &'static str,
    /// Its size.
    pub size: f64,
    /// Whether randomized training met it.
    pub inside_training: bool,
    /// The task metric's name.
    pub metric_name: String,
    /// The mean task metric.
    pub metric: f64,
    /// The mean collisions per episode.
    pub collisions: f64,
}

/// One cell, variant and perturbation over seeds.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SummaryRow {
    /// The task.
    pub task: String,
    /// The reward variant.
    pub reward: String,
    /// `nominal` or `randomized`.
    pub variant: &'static str,
    /// The perturbation's kind.
    pub perturbation: &'static str,
    /// Its size.
    pub size: f64,
    /// Whether randomized training met it.
    pub inside_training: bool,
    /// Seeds.
    pub runs: usize,
    /// The mean over seeds of the task metric.
    pub metric: f64,
    /// Its 95% bootstrap interval's bounds.
    pub metric_low: f64,
    /// See `metric_low`.
    pub metric_high: f64,
    /// The mean over seeds of the collisions per episode.
    pub collisions: f64,
}

/// What the study wrote.
#[derive(Debug, Clone)]
pub struct RobustnessReport {
    /// Every policy on every perturbation.
    pub rows: Vec<EvalRow>,
    /// Over seeds.
    pub summary: Vec<SummaryRow>,
    /// The files written.
    pub files: Vec<PathBuf>,
}

fn bad(message: String) -> Error {
    Error::Invalid(format!("repro robustness: {message}"))
}

/// A variant's preset with the options' seeds and episodes.
fn preset(args: &RobustnessArgs, scenarios: &Scenarios, name: &str) -> Result<Preset> {
    let path = scenarios.resolve(Kind::Grid, name)?;
    let mut preset = Preset::load(&path)?;
    if args.seeds == 0 || args.seeds > grid::MAX_SEEDS {
        return Err(bad(format!(
            "--seeds must be in 1..={} (got {})",
            grid::MAX_SEEDS,
            args.seeds
        )));
    }
    if args.episodes == 0 || args.episodes > grid::MAX_EPISODES {
        return Err(bad(format!(
            "--episodes must be in 1..={} (got {})",
            grid::MAX_EPISODES,
            args.episodes
        )));
    }
    preset.file.seeds = args.seeds;
    preset.file.episodes = preset
        .file
        .tasks
        .iter()
        .map(|t| (t.clone(), args.episodes))
        .collect();
    Ok(preset)
}

/// Evaluates the run in `dir` on every perturbation.
fn evaluate_run(
    dir: &Path,
    variant: &'static str,
    seeds: &[u64],
    perturbations: &[Perturbation],
) -> Result<Vec<EvalRow>> {
    let mut trained = load_trained(dir)?;
    let config = &trained.config;
    let machine =
        Machine::from_source(&config.machine_text, &config.machine_file).map_err(|cause| Error::Machine {
            context: dir.display().to_string(),
            cause,
        })?;
    let (metric_name, _) = trained.task.kind.primary_metric();
    let mut rows = Vec::with_capacity(perturbations.len());
    for p in perturbations {
        let mut task = trained.task.clone();
        task.randomize = Some(p.randomize.clone());
        let mut env = ShapedTask::new(&task, &machine, config.agent.gamma, config.phase_observation)?;
        let evaluation = grid::evaluate(&mut trained.dqn, &mut env, seeds, &config.id, None)?;
        rows.push(EvalRow {
            task: config.task.clone(),
            reward: config.reward.clone(),
            variant,
            seed: config.seed,
            perturbation: p.kind,
            size: p.size,
            inside_training: p.inside_training,
            metric_name: metric_name.to_string(),
            metric: robobo_report::mean(&evaluation.metric).unwrap_or(f64::NAN),
            collisions: evaluation.mean_collisions(),
        });
    }
    Ok(rows)
}

/// Trains (or resumes) both grids, evaluates every policy on every perturbation and writes the study's
/// files into `args.out`.
pub fn run_study(args: &RobustnessArgs, code: &CodeVersion) -> Result<RobustnessReport> {
    if args.eval_episodes == 0 {
        return Err(bad("--eval-episodes must be at least 1".into()));
    }
    let scenarios = Scenarios::new(&args.scenarios);
    let grids = VARIANTS
        .iter()
        .map(|(variant, name)| {
            Ok((
                *variant,
                grid::validate(preset(args, &scenarios, name)?, &scenarios)?,
            ))
        })
        .collect::<Result<Vec<_>>>()?;
    let mut runs = Vec::new();
    for (variant, validated) in &grids {
        let options = GridOptions {
            out: args.out.join(variant),
            shard: Shard::WHOLE,
            resume: !args.overwrite,
            overwrite: args.overwrite,
            jobs: args.jobs,
            code: code.clone(),
        };
        let outcome = robobo_runner::run_grid_with_progress(validated, &options)?;
        runs.extend(
            outcome
                .results
                .iter()
                .map(|r| (*variant, run_dir(&options.out, &r.id))),
        );
    }
    let seeds: Vec<u64> = (0..u64::from(args.eval_episodes))
        .map(|i| EVAL_SEED_BASE + EVAL_SEED_OFFSET + i)
        .collect();
    let perturbations = perturbations();
    eprintln!(
        "evaluating {} policies on {} robots, {} episodes each",
        runs.len(),
        perturbations.len(),
        seeds.len()
    );
    let pool = thread_pool(args.jobs)?;
    let per_run = pool.install(|| {
        runs.par_iter()
            .map(|(variant, dir)| evaluate_run(dir, variant, &seeds, &perturbations))
            .collect::<Result<Vec<_>>>()
    })?;
    let mut rows: Vec<EvalRow> = per_run.into_iter().flatten().collect();
    let order = |p: &str| {
        perturbations
            .iter()
            .position(|q| q.kind == p)
            .unwrap_or(usize::MAX)
    };
    rows.sort_by(|a, b| {
        (&a.task, &a.reward, a.variant, a.seed, order(a.perturbation))
            .cmp(&(&b.task, &b.reward, b.variant, b.seed, order(b.perturbation)))
            .then(a.size.total_cmp(&b.size))
    });
    let summary = summarise(&rows, &perturbations);
    let mut report = RobustnessReport {
        rows,
        summary,
        files: Vec::new(),
    };
    report.files = write_files(&args.out, args, &report)?;
    Ok(report)
}

/// The distinct `(task, reward)` cells of `items`, in the order they first appear.
fn cells_of<'a, T: 'a>(
    items: &'a [T],
    cell: impl Fn(&'a T) -> (&'a str, &'a str),
) -> Vec<(&'a str, &'a str)> {
    let mut cells = Vec::new();
    for item in items {
        let c = cell(item);
        if !cells.contains(&c) {
            cells.push(c);
        }
    }
    cells
}

/// Means over seeds with 95% bootstrap intervals, per cell, variant and perturbation.
pub fn summarise(rows: &[EvalRow], perturbations: &[Perturbation]) -> Vec<SummaryRow> {
    let mut out = Vec::new();
    for (task, reward) in cells_of(rows, |r: &EvalRow| (r.task.as_str(), r.reward.as_str())) {
        for (variant, _) in VARIANTS {
            for p in perturbations {
                let of: Vec<&EvalRow> = rows
                    .iter()
                    .filter(|r| r.task == task && r.reward == reward && r.variant == variant)
                    .filter(|r| r.perturbation == p.kind && r.size == p.size)
                    .collect();
                if of.is_empty() {
                    continue;
                }
                let metrics: Vec<f64> = of.iter().map(|r| r.metric).collect();
                let ci = bootstrap_mean_ci(&metrics, 0.95, 10_000, 0);
                out.push(SummaryRow {
                    task: task.to_string(),
                    reward: reward.to_string(),
                    variant,
                    perturbation: p.kind,
                    size: p.size,
                    inside_training: p.inside_training,
                    runs: of.len(),
                    metric: robobo_report::mean(&metrics).unwrap_or(f64::NAN),
                    metric_low: ci.map_or(f64::NAN, |c| c.low),
                    metric_high: ci.map_or(f64::NAN, |c| c.high),
                    collisions: robobo_report::mean(&of.iter().map(|r| r.collisions).collect::<Vec<_>>())
                        .unwrap_or(f64::NAN),
                });
            }
        }
    }
    out
}

/// The summary row of `cell`, `variant` and perturbation `(kind, size)`.
fn find<'a>(
    summary: &'a [SummaryRow],
    (task, reward): (&str, &str),
    variant: &str,
    kind: &str,
    size: f64,
) -> Option<&'a SummaryRow> {
    summary.iter().find(|s| {
        s.task == task
            && s.reward == reward
            && s.variant == variant
            && s.perturbation == kind
            && s.size == size
    })
}

/// One cell's result in a line: randomization's cost and gains, each the randomized minus the nominal
/// policies' task metric (in the task's unit).
#[derive(Debug, Clone, PartialEq)]
pub struct Headline {
    /// The task.
    pub task: String,
    /// The reward variant.
    pub reward: String,
    /// The nominal policies on the nominal robot.
    pub nominal: f64,
    /// On the nominal robot.
    pub cost: f64,
    /// The mean over the perturbed robots outside the training ranges.
    pub gain_outside: f64,
    /// The mean over the perturbed robots inside them.
    pub gain_inside: f64,
}

/// Per cell: the randomized policies' cost on the nominal robot and their mean gain over the perturbed
/// robots outside and inside the training ranges.
pub fn headline(summary: &[SummaryRow]) -> Vec<Headline> {
    cells_of(summary, |s: &SummaryRow| (s.task.as_str(), s.reward.as_str()))
        .into_iter()
        .map(|(task, reward)| {
            let cell = (task, reward);
            let metric = |variant: &str, s: &SummaryRow| {
                find(summary, cell, variant, s.perturbation, s.size).map_or(f64::NAN, |r| r.metric)
            };
            let nominal_on_nominal =
                find(summary, cell, "nominal", "nominal", 0.0).map_or(f64::NAN, |r| r.metric);
            let cost = find(summary, cell, "randomized", "nominal", 0.0).map_or(f64::NAN, |r| r.metric)
                - nominal_on_nominal;
            let gains = |inside: bool| {
                let d: Vec<f64> = summary
                    .iter()
                    .filter(|s| s.task == task && s.reward == reward && s.variant == "nominal")
                    .filter(|s| s.perturbation != "nominal" && s.inside_training == inside)
                    .map(|s| metric("randomized", s) - s.metric)
                    .collect();
                robobo_report::mean(&d).unwrap_or(f64::NAN)
            };
            Headline {
                task: task.to_string(),
                reward: reward.to_string(),
                nominal: nominal_on_nominal,
                cost,
                gain_outside: gains(false),
                gain_inside: gains(true),
            }
        })
        .collect()
}

fn write_files(out: &Path, args: &RobustnessArgs, report: &RobustnessReport) -> Result<Vec<PathBuf>> {
    let mut files = Outputs::new(out)?;
    files.csv("robustness.csv", &report.rows)?;
    files.csv("robustness_summary.csv", &report.summary)?;
    let md = markdown(args, report);
    files.write("robustness.md", md.as_bytes())?;
    files.write("robustness.html", html(&md).as_bytes())?;
    plot_robustness(&files.add("robustness.png"), &report.summary)?;
    Ok(files.into_files())
}

/// The study's Markdown: the headline per cell, then every perturbation's means and intervals.
pub fn markdown(args: &RobustnessArgs, report: &RobustnessReport) -> String {
    let mut md = String::from("# Robustness: nominal and randomized policies on perturbed robots\n\n");
    let _ = writeln!(
        md,
        "{} seeds per cell and variant, {} training episodes per run on the deployable observation, {} greedy \
         episodes per policy and robot (seeds from {}). Means over seeds with 95% bootstrap intervals. A \
         perturbation marked `in` lies inside the randomized policies' training ranges.\n",
        args.seeds,
        args.episodes,
        args.eval_episodes,
        EVAL_SEED_BASE + EVAL_SEED_OFFSET
    );
    md.push_str("| task | reward | nominal policy, nominal robot | cost of randomization there | gain on robots outside the ranges | gain inside |\n");
    md.push_str("| --- | --- | ---: | ---: | ---: | ---: |\n");
    for h in headline(&report.summary) {
        let _ = writeln!(
            md,
            "| {} | {} | {:.2} | {:+.2} | {:+.2} | {:+.2} |",
            h.task, h.reward, h.nominal, h.cost, h.gain_outside, h.gain_inside
        );
    }
    md.push_str(
        "\n(Gains and cost are randomized minus nominal policies' task metric, in the task's unit.)\n",
    );
    for (task, reward) in cells_of(&report.rows, |r: &EvalRow| (r.task.as_str(), r.reward.as_str())) {
        let metric = (report.rows.iter())
            .find(|r| r.task == task && r.reward == reward)
            .map_or("", |r| r.metric_name.as_str());
        let _ = writeln!(md, "\n## {task}, {reward} ({metric}; collisions per episode)\n");
        md.push_str(
            "| robot | | nominal policies | randomized policies | collisions nominal / randomized |\n",
        );
        md.push_str("| --- | --- | ---: | ---: | ---: |\n");
        for s in report
            .summary
            .iter()
            .filter(|s| s.task == task && s.reward == reward && s.variant == "nominal")
        {
            let r = find(
                &report.summary,
                (task, reward),
                "randomized",
                s.perturbation,
                s.size,
            );
            let cell =
                |x: &SummaryRow| format!("{:.2} [{:.2}, {:.2}]", x.metric, x.metric_low, x.metric_high);
            let _ = writeln!(
                md,
                "| {} {} | {} | {} | {} | {:.1} / {} |",
                s.perturbation,
                if s.perturbation == "nominal" {
                    String::new()
                } else {
                    format!("{}", s.size)
                },
                if s.inside_training { "in" } else { "out" },
                cell(s),
                r.map_or("-".into(), cell),
                s.collisions,
                r.map_or("-".into(), |r| format!("{:.1}", r.collisions)),
            );
        }
    }
    md
}

/// The study's page: the plot, the tables, and the two grids' learning curves beside them.
fn html(md: &str) -> String {
    let escape = |t: &str| t.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;");
    let mut page = String::from(
        "<!doctype html>\n<html><head><meta charset=\"utf-8\"><title>Robustness</title>\n<style>body{font-family:sans-serif;\
         max-width:1900px;margin:auto}img{max-width:100%}pre{white-space:pre-wrap}</style></head><body>\n\
         <h1>Robustness: nominal and randomized policies on perturbed robots</h1>\n\
         <img src=\"robustness.png\" alt=\"task metric against each perturbation's size\">\n\
         <h2>Learning curves</h2>\n",
    );
    for (variant, _) in VARIANTS {
        let _ = writeln!(
            page,
            "<h3>{variant} (<a href=\"{variant}/report.html\">its report</a>)</h3>\n<img src=\"{variant}/plots/overview.png\" alt=\"{variant} learning curves\">"
        );
    }
    let _ = writeln!(page, "<h2>Tables</h2>\n<pre>{}</pre>\n</body></html>", escape(md));
    page
}

const NOMINAL_COLOUR: RGBColor = RGBColor(31, 119, 180);
const RANDOMIZED_COLOUR: RGBColor = RGBColor(214, 96, 20);

/// One row of panels per cell, one column per perturbation kind: the task metric against the size, the
/// nominal and the randomized policies with their 95% intervals; the nominal robot is each kind's point at
/// its nominal size.
fn plot_robustness(path: &Path, summary: &[SummaryRow]) -> Result<()> {
    let cells = cells_of(summary, |s: &SummaryRow| (s.task.as_str(), s.reward.as_str()));
    let (columns, rows) = (KINDS.len(), cells.len().max(1));
    let (width, height) = (300 * columns as u32 + 40, 240 * rows as u32 + 80);
    Ok(render_png(path, (width, height), |root: &PlotArea<'_>| {
        root.fill(&WHITE)?;
        let (title, body) = root.split_vertically(60);
        title.draw_text(
            "Task metric on perturbed robots: nominal (blue) and randomized (orange) policies, 95% intervals",
            &(FONT_FAMILY, 22).into_font().color(&BLACK),
            (20, 18),
        )?;
        let panels = body.split_evenly((rows, columns));
        for (r, &(task, reward)) in cells.iter().enumerate() {
            let points = |variant: &str, kind: &str, nominal_size: f64| -> Vec<(f64, f64, f64, f64)> {
                let mut p: Vec<(f64, f64, f64, f64)> = summary
                    .iter()
                    .filter(|s| s.task == task && s.reward == reward && s.variant == variant)
                    .filter(|s| s.perturbation == kind || s.perturbation == "nominal")
                    .map(|s| {
                        let x = if s.perturbation == "nominal" {
                            nominal_size
                        } else {
                            s.size
                        };
                        (x, s.metric, s.metric_low, s.metric_high)
                    })
                    .collect();
                p.sort_by(|a, b| a.0.total_cmp(&b.0));
                p
            };
            let cell_rows: Vec<&SummaryRow> = summary
                .iter()
                .filter(|s| s.task == task && s.reward == reward)
                .collect();
            let top = cell_rows
                .iter()
                .map(|s| s.metric_high)
                .filter(|v| v.is_finite())
                .fold(0.0f64, f64::max);
            let top = if top > 0.0 { top * 1.1 } else { 1.0 };
            for (c, &(kind, nominal_size, axis)) in KINDS.iter().enumerate() {
                let nominal = points("nominal", kind, nominal_size);
                let randomized = points("randomized", kind, nominal_size);
                let xs = nominal.iter().chain(&randomized).map(|p| p.0);
                let (lo, hi) = xs.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
                    (a.min(x), b.max(x))
                });
                let (lo, hi) = if lo.is_finite() && hi > lo {
                    (lo, hi)
                } else {
                    (nominal_size - 1.0, nominal_size + 1.0)
                };
                let pad = (hi - lo) * 0.08;
                let panel = &panels[r * columns + c];
                let mut chart = ChartBuilder::on(panel)
                    .caption(format!("{task}, {reward}"), (FONT_FAMILY, 14))
                    .margin(6)
                    .x_label_area_size(34)
                    .y_label_area_size(44)
                    .build_cartesian_2d(lo - pad..hi + pad, 0.0..top)?;
                chart
                    .configure_mesh()
                    .x_desc(axis)
                    .x_labels(5)
                    .y_labels(5)
                    .axis_desc_style((FONT_FAMILY, 12))
                    .label_style((FONT_FAMILY, 11))
                    .light_line_style(RGBColor(238, 238, 238))
                    .draw()?;
                for (points, colour) in [(&nominal, NOMINAL_COLOUR), (&randomized, RANDOMIZED_COLOUR)] {
                    let band: Vec<(f64, f64)> = points
                        .iter()
                        .map(|p| (p.0, p.3))
                        .chain(points.iter().rev().map(|p| (p.0, p.2)))
                        .filter(|p| p.1.is_finite())
                        .collect();
                    chart.draw_series(std::iter::once(Polygon::new(band, colour.mix(0.18).filled())))?;
                    chart.draw_series(LineSeries::new(
                        points.iter().map(|p| (p.0, p.1)),
                        colour.stroke_width(2),
                    ))?;
                    chart.draw_series(points.iter().map(|p| Circle::new((p.0, p.1), 3, colour.filled())))?;
                }
            }
        }
        Ok(())
    })?)
}

/// Runs the study and prints its headline table and where its files are.
pub fn run_cli(args: &RobustnessArgs, code: &CodeVersion) -> Result<()> {
    let report = run_study(args, code)?;
    for h in headline(&report.summary) {
        println!(
            "{:10} {:14} nominal {:8.2}  cost of randomization {:+8.2}  gain outside the ranges {:+8.2}  inside {:+8.2}",
            h.task, h.reward, h.nominal, h.cost, h.gain_outside, h.gain_inside
        );
    }
    for file in &report.files {
        println!("wrote {}", file.display());
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_perturbations_are_valid_robots_marked_by_the_training_ranges() {
        let randomized = include_str!("../../../scenarios/grids/robustness/randomized.ron");
        let preset = Preset::parse(randomized, Path::new("randomized.ron")).unwrap();
        let training = preset.file.randomize.unwrap();
        for p in perturbations() {
            p.randomize
                .check(&|field, message| format!("{field}: {message}"))
                .unwrap();
            let inside = match p.kind {
                "nominal" => true,
                "ir_gain" => (training.ir_gain.0..=training.ir_gain.1).contains(&p.size),
                "ir_noise" => p.size <= training.ir_noise,
                "dead_sensor" => training.dead_sensor > 0.0,
                "motor_ratio" => (training.motor_ratio.0..=training.motor_ratio.1).contains(&p.size),
                "latency" => p.size <= f64::from(training.latency.1),
                "ir_curve" => training.ir_curve.is_some(),
                other => panic!("unknown kind {other}"),
            };
            assert_eq!(p.inside_training, inside, "{p:?}");
        }
        // The nominal preset is the randomized one without its randomization.
        let nominal = include_str!("../../../scenarios/grids/robustness/nominal.ron");
        let nominal = Preset::parse(nominal, Path::new("nominal.ron")).unwrap();
        let mut same = Preset::parse(randomized, Path::new("randomized.ron"))
            .unwrap()
            .file;
        same.randomize = None;
        assert_eq!(nominal.file, same);
    }

    #[test]
    fn the_headline_is_randomized_minus_nominal() {
        let row = |variant, perturbation, size, inside_training, metric| SummaryRow {
            task: "collect".into(),
            reward: "observation".into(),
            variant,
            perturbation,
            size,
            inside_training,
            runs: 5,
            metric,
            metric_low: metric - 1.0,
            metric_high: metric + 1.0,
            collisions: 0.0,
        };
        let summary = [
            row("nominal", "nominal", 0.0, true, 6.0),
            row("nominal", "ir_gain", 2.0, false, 2.0),
            row("nominal", "ir_gain", 0.5, false, 3.0),
            row("nominal", "latency", 1.0, true, 5.0),
            row("randomized", "nominal", 0.0, true, 5.5),
            row("randomized", "ir_gain", 2.0, false, 4.0),
            row("randomized", "ir_gain", 0.5, false, 4.0),
            row("randomized", "latency", 1.0, true, 5.5),
        ];
        let h = headline(&summary);
        let expected = Headline {
            task: "collect".into(),
            reward: "observation".into(),
            nominal: 6.0,
            cost: -0.5,
            gain_outside: 1.5,
            gain_inside: 0.5,
        };
        assert_eq!(h, vec![expected]);
    }
}
