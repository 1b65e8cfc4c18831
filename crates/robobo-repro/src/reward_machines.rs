//! `robobo-lab repro reward-machines`: the office-world experiments of the reference implementation of
//! reward machines (Toro Icarte et al., JAIR 2022) with agent's tabular Q-learner on reward-fsm's imports
//! of the reference's machines: Q-learning (`ql`), Q-learning with automatic shaping (`ql-rs`),
//! counterfactual experience (`crm`) and both (`crm-rs`), on the single task `t3` (`office-single`) and
//! on the four tasks in turn (`office`), with the reference's settings (discount 0.9, epsilon 0.1,
//! learning rate 0.5, q-init 2, 100,000 steps, 1,000-step episodes, 60 seeds, shaping discount 0.9).
//!
//! Every episode's reward per step is normalised by the optimal policy's (the exact expectation under the
//! same epsilon-greedy exploration, [`office::optimal_arps`]) and summarised exactly as the reference's
//! `export_results.py` does ([`export_curve`]); the published 25/50/75 percentiles (compiled in from
//! `assets/reward_machines/`) are drawn and tabulated beside ours.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use agent::{QLearner, QLearningConfig};
use plotters::prelude::*;
use rayon::prelude::*;
use serde::Serialize;

use super::office::{self, OfficeTask};
use crate::error::{ReproError, table_head};
use crate::outputs::{Outputs, thread_pool};
use robobo_bench::{Figure, median};
use robobo_report::{FONT_FAMILY as FAMILY, PlotArea, draw_legend, quantile_sorted, render_png};

/// The reference's discount, for learning and for the shaping potentials (`--gamma`, `--rs_gamma`).
pub const GAMMA: f64 = 0.9;
/// Steps of one export tick (`num_total_steps / max_length` in `export_results.py`).
const TICK: u64 = 1000;

/// `robobo-lab repro reward-machines`.
#[derive(Debug, Clone, clap::Args)]
pub struct RewardMachinesArgs {
    /// Seeds per method and setting (the reference's 60).
    #[arg(long, default_value_t = 60)]
    pub seeds: u64,
    /// Environment steps per run (the reference's 100,000).
    #[arg(long, default_value_t = 100_000)]
    pub steps: u64,
    /// Worker threads, one run each.
    #[arg(long, default_value_t = 1)]
    pub jobs: usize,
    /// Where `reward_machines.md`, `curves.csv`, `runs.csv`, `optimal.csv` and `reward_machines.png` go.
    #[arg(long, default_value = "runs/reward_machines")]
    pub out: PathBuf,
}

/// The four learners, named as the reference's result folders.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Method {
    /// Q-learning on the product of world and machine state.
    Ql,
    /// Q-learning with automatic shaping.
    QlRs,
    /// Q-learning with counterfactual experience.
    Crm,
    /// Counterfactual experience with automatic shaping.
    CrmRs,
}

impl Method {
    /// All four, in the reference's order.
    pub const ALL: [Method; 4] = [Method::Ql, Method::QlRs, Method::Crm, Method::CrmRs];

    /// The reference's name.
    pub fn name(self) -> &'static str {
        match self {
            Method::Ql => "ql",
            Method::QlRs => "ql-rs",
            Method::Crm => "crm",
            Method::CrmRs => "crm-rs",
        }
    }

    fn shaping(self) -> bool {
        matches!(self, Method::QlRs | Method::CrmRs)
    }

    fn counterfactual(self) -> bool {
        matches!(self, Method::Crm | Method::CrmRs)
    }
}

/// The two settings.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Setting {
    /// Task `t3` alone (`Office-single-v0`).
    Single,
    /// Tasks `t1` ... `t4`, one per episode in turn (`Office-v0`).
    Multi,
}

impl Setting {
    /// Both.
    pub const ALL: [Setting; 2] = [Setting::Single, Setting::Multi];

    /// The reference's name.
    pub fn name(self) -> &'static str {
        match self {
            Setting::Single => "office-single",
            Setting::Multi => "office",
        }
    }

    /// The machines, in the order the episodes take them.
    pub fn tasks(self) -> &'static [&'static str] {
        match self {
            Setting::Single => &["t3"],
            Setting::Multi => &["t1", "t2", "t3", "t4"],
        }
    }

    /// Episodes in the moving average of `export_results.py` (`num_episodes_avg`).
    pub fn window(self) -> usize {
        match self {
            Setting::Single => 100,
            Setting::Multi => 400,
        }
    }

    /// The normalisers `export_results.py` hard-codes (Monte Carlo estimates of its
    /// `test_optimal_policies.py`, one million episodes), for comparison with ours.
    pub fn reference_optimal(self) -> &'static [f64] {
        match self {
            // The single-task export reuses the four-task run's t3 value.
            Setting::Single => &[0.031344625839253674],
            Setting::Multi => &[
                0.07293349939375451,
                0.031371219723777224,
                0.031344625839253674,
                0.028068145364196,
            ],
        }
    }

    /// The published summary of `method` in this setting.
    fn published(self, method: Method) -> &'static str {
        match (self, method) {
            (Setting::Single, Method::Ql) => {
                include_str!("../../../assets/reward_machines/office-single-ql.txt")
            }
            (Setting::Single, Method::QlRs) => {
                include_str!("../../../assets/reward_machines/office-single-ql-rs.txt")
            }
            (Setting::Single, Method::Crm) => {
                include_str!("../../../assets/reward_machines/office-single-crm.txt")
            }
            (Setting::Single, Method::CrmRs) => {
                include_str!("../../../assets/reward_machines/office-single-crm-rs.txt")
            }
            (Setting::Multi, Method::Ql) => include_str!("../../../assets/reward_machines/office-ql.txt"),
            (Setting::Multi, Method::QlRs) => {
                include_str!("../../../assets/reward_machines/office-ql-rs.txt")
            }
            (Setting::Multi, Method::Crm) => include_str!("../../../assets/reward_machines/office-crm.txt"),
            (Setting::Multi, Method::CrmRs) => {
                include_str!("../../../assets/reward_machines/office-crm-rs.txt")
            }
        }
    }
}

/// One training run: its episodes' lengths and unshaped returns (the reference's `monitor.csv`).
#[derive(Debug, Clone, PartialEq)]
pub struct RunOutcome {
    /// The setting.
    pub setting: Setting,
    /// The learner.
    pub method: Method,
    /// The seed.
    pub seed: u64,
    /// `(steps, unshaped return)` of every finished episode, in order.
    pub episodes: Vec<(u64, f64)>,
    /// Environment steps taken.
    pub steps: u64,
    /// Q-updates made.
    pub updates: u64,
    /// Wall time of the training loop, seconds.
    pub seconds: f64,
}

/// Trains one run.
pub fn run_one(setting: Setting, method: Method, seed: u64, steps: u64) -> Result<RunOutcome, ReproError> {
    let shaping = method.shaping().then_some(GAMMA);
    let machines = setting
        .tasks()
        .iter()
        .map(|t| office::office_machine(t, shaping))
        .collect::<Result<Vec<_>, _>>()?;
    let mut task = OfficeTask::new(&machines, GAMMA, method.counterfactual())?;
    let mut learner = QLearner::new(
        agent::FiniteMdp::num_states(&task),
        office::ACTIONS,
        QLearningConfig::default(),
        seed,
    )?;
    let mut episodes = Vec::with_capacity(8192);
    let record = |env: &OfficeTask, r: &agent::EpisodeRecord| episodes.push((r.steps, env.unshaped_return()));
    let started = Instant::now();
    let training = if method.counterfactual() {
        learner.train_counterfactual(&mut task, steps, record)?
    } else {
        learner.train(&mut task, steps, record)?
    };
    Ok(RunOutcome {
        setting,
        method,
        seed,
        episodes,
        steps: training.steps,
        updates: training.updates,
        seconds: started.elapsed().as_secs_f64(),
    })
}

/// The moving averages one run contributes to each tick, as `export_results.py`'s loop computes them:
/// `(tick index, mean of the last `window` normalised rewards per step)`. Its quirks are kept: an episode
/// that ends exactly on a tick is added before the average and files it one tick late (at
/// `(steps + 2 l) / tick - 1`); an episode that crosses a tick files the average before it; the loop
/// stops once `steps + l` (with `steps` already advanced) reaches `max_length` ticks. A tick an index
/// past the end (where Python would raise) is dropped.
pub fn export_run(
    episodes: &[(u64, f64)],
    optimal: &[f64],
    window: usize,
    max_length: usize,
) -> Vec<(usize, f64)> {
    let mut out = Vec::new();
    let mut steps = 0u64;
    let mut rewards = std::collections::VecDeque::with_capacity(window);
    let mean = |r: &std::collections::VecDeque<f64>| r.iter().sum::<f64>() / r.len().max(1) as f64;
    let push = |rewards: &mut std::collections::VecDeque<f64>, v: f64| {
        if rewards.len() == window {
            rewards.pop_front();
        }
        rewards.push_back(v);
    };
    for (i, &(l, r)) in episodes.iter().enumerate() {
        if l == 0 || optimal.is_empty() {
            continue;
        }
        let per_step = (r / l as f64) / optimal[i % optimal.len()];
        if (steps + l).is_multiple_of(TICK) {
            steps += l;
            push(&mut rewards, per_step);
            let index = ((steps + l) / TICK) as usize;
            if (1..=max_length).contains(&index) {
                out.push((index - 1, mean(&rewards)));
            }
        } else {
            if steps / TICK != (steps + l) / TICK {
                let index = ((steps + l) / TICK) as usize;
                if (1..=max_length).contains(&index) && !rewards.is_empty() {
                    out.push((index - 1, mean(&rewards)));
                }
            }
            steps += l;
            push(&mut rewards, per_step);
        }
        if (steps + l) / TICK == max_length as u64 {
            break;
        }
    }
    out
}

/// One tick of a summary: thousands of steps and the 25/50/75 percentiles over runs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CurvePoint {
    /// Thousands of training steps.
    pub thousands: f64,
    /// The percentiles.
    pub p: [f64; 3],
}

/// The summary `export_results.py` writes: for each tick that every run filed exactly one value for,
/// the 25th, 50th and 75th percentiles (numpy's linear interpolation).
pub fn export_curve(runs: &[Vec<(usize, f64)>], max_length: usize) -> Vec<CurvePoint> {
    let mut stats = vec![Vec::new(); max_length];
    for run in runs {
        for &(i, v) in run {
            stats[i].push(v);
        }
    }
    stats
        .into_iter()
        .enumerate()
        .filter(|(_, s)| !s.is_empty() && s.len() == runs.len())
        .map(|(i, mut s)| {
            s.sort_by(f64::total_cmp);
            let q = |p| quantile_sorted(&s, p).unwrap_or(f64::NAN);
            CurvePoint {
                thousands: (i + 1) as f64 * TICK as f64 / 1000.0,
                p: [q(0.25), q(0.5), q(0.75)],
            }
        })
        .collect()
}

/// Reads a published summary (`steps/1000 <tab> p25 <tab> p50 <tab> p75` per line).
pub fn parse_published(text: &str, origin: &str) -> Result<Vec<CurvePoint>, ReproError> {
    text.lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(n, line)| {
            let values: Vec<f64> = line
                .split_whitespace()
                .map(str::parse)
                .collect::<Result<_, _>>()
                .map_err(|e| ReproError::Options(format!("{origin}:{}: {e}", n + 1)))?;
            match values[..] {
                [thousands, p25, p50, p75] => Ok(CurvePoint {
                    thousands,
                    p: [p25, p50, p75],
                }),
                _ => Err(ReproError::Options(format!(
                    "{origin}:{}: expected 4 numbers, found {}",
                    n + 1,
                    values.len()
                ))),
            }
        })
        .collect()
}

/// One row of `curves.csv`.
#[derive(Debug, Serialize)]
struct CurveRow {
    setting: &'static str,
    method: &'static str,
    thousand_steps: f64,
    p25: Option<f64>,
    p50: Option<f64>,
    p75: Option<f64>,
    published_p25: Option<f64>,
    published_p50: Option<f64>,
    published_p75: Option<f64>,
}

/// One row of `runs.csv`.
#[derive(Debug, Serialize)]
struct RunRow {
    setting: &'static str,
    method: &'static str,
    seed: u64,
    episodes: usize,
    steps: u64,
    updates: u64,
    seconds: f64,
}

/// One row of `optimal.csv`.
#[derive(Debug, Serialize)]
struct OptimalRow {
    task: &'static str,
    optimal_value_at_start: f64,
    greedy_steps: u64,
    arps_exact: f64,
    arps_sd: f64,
    arps_reference: f64,
}

/// One (setting, method) compared with its published curve.
#[derive(Debug, Clone, PartialEq)]
pub struct Comparison {
    /// The setting.
    pub setting: Setting,
    /// The learner.
    pub method: Method,
    /// Our curve.
    pub ours: Vec<CurvePoint>,
    /// The published one.
    pub published: Vec<CurvePoint>,
}

impl Comparison {
    fn both(&self) -> impl Iterator<Item = (&CurvePoint, &CurvePoint)> {
        self.ours.iter().filter_map(|o| {
            self.published
                .iter()
                .find(|p| (p.thousands - o.thousands).abs() < 1e-9)
                .map(|p| (o, p))
        })
    }

    /// The medians at `thousands` (ours, published).
    pub fn medians_at(&self, thousands: f64) -> (Option<f64>, Option<f64>) {
        let at = |c: &[CurvePoint]| {
            c.iter()
                .find(|p| (p.thousands - thousands).abs() < 1e-9)
                .map(|p| p.p[1])
        };
        (at(&self.ours), at(&self.published))
    }

    /// The mean absolute difference of the medians over the ticks both have.
    pub fn mean_abs_median_difference(&self) -> f64 {
        let d: Vec<f64> = self.both().map(|(o, p)| (o.p[1] - p.p[1]).abs()).collect();
        d.iter().sum::<f64>() / d.len().max(1) as f64
    }

    /// The share of the common ticks where our median lies within the published 25-75 band.
    pub fn inside_published_band(&self) -> f64 {
        let (mut inside, mut n) = (0usize, 0usize);
        for (o, p) in self.both() {
            n += 1;
            inside += usize::from(o.p[1] >= p.p[0] && o.p[1] <= p.p[2]);
        }
        inside as f64 / n.max(1) as f64
    }

    /// The first tick (thousands of steps) where a curve's median reaches `level`.
    pub fn first_reaching(curve: &[CurvePoint], level: f64) -> Option<f64> {
        curve.iter().find(|p| p.p[1] >= level).map(|p| p.thousands)
    }
}

/// What the study produced.
#[derive(Debug)]
pub struct Report {
    /// Every (setting, method).
    pub comparisons: Vec<Comparison>,
    /// Speed figures (`name value unit`).
    pub figures: Vec<Figure>,
    /// The files written.
    pub files: Vec<PathBuf>,
}

/// Runs the study: every run, the export, the files.
pub fn run_study(args: &RewardMachinesArgs) -> Result<Report, ReproError> {
    if args.seeds == 0 || args.steps == 0 {
        return Err(ReproError::Options(
            "--seeds and --steps must be at least 1".into(),
        ));
    }
    robobo_runner::files::create_dir(&args.out)?;
    let max_length = args.steps.div_ceil(TICK) as usize;
    // The normalisers: the exact expected reward per step of the optimal policy under exploration.
    let epsilon = QLearningConfig::default().epsilon;
    let limit = QLearningConfig::default().max_episode_steps;
    let mut optimal_rows = Vec::new();
    for (i, (task, _)) in office::OFFICE_MACHINES.iter().enumerate() {
        let optimal = office::optimal_arps(&office::office_machine(task, None)?, GAMMA, epsilon, limit)?;
        optimal_rows.push(OptimalRow {
            task,
            optimal_value_at_start: optimal.start_value,
            greedy_steps: optimal.greedy_steps,
            arps_exact: optimal.arps,
            arps_sd: optimal.arps_sd,
            arps_reference: Setting::Multi.reference_optimal()[i],
        });
    }
    let normaliser = |setting: Setting| -> Vec<f64> {
        setting
            .tasks()
            .iter()
            .filter_map(|t| optimal_rows.iter().find(|r| r.task == *t).map(|r| r.arps_exact))
            .collect()
    };

    let jobs: Vec<(Setting, Method, u64)> = Setting::ALL
        .iter()
        .flat_map(|&s| {
            Method::ALL
                .iter()
                .flat_map(move |&m| (0..args.seeds).map(move |seed| (s, m, seed)))
        })
        .collect();
    let pool = thread_pool(args.jobs)?;
    let runs: Vec<RunOutcome> = pool.install(|| {
        jobs.par_iter()
            .map(|&(s, m, seed)| run_one(s, m, seed, args.steps))
            .collect::<Result<_, _>>()
    })?;

    let mut comparisons = Vec::new();
    let mut figures = Vec::new();
    for setting in Setting::ALL {
        let optimal = normaliser(setting);
        for method in Method::ALL {
            let of: Vec<&RunOutcome> = runs
                .iter()
                .filter(|r| r.setting == setting && r.method == method)
                .collect();
            let exported: Vec<Vec<(usize, f64)>> = of
                .iter()
                .map(|r| export_run(&r.episodes, &optimal, setting.window(), max_length))
                .collect();
            let origin = format!("assets/reward_machines/{}-{}.txt", setting.name(), method.name());
            comparisons.push(Comparison {
                setting,
                method,
                ours: export_curve(&exported, max_length),
                published: parse_published(setting.published(method), &origin)?,
            });
            let rates: Vec<f64> = of.iter().map(|r| r.steps as f64 / r.seconds.max(1e-9)).collect();
            figures.push(Figure::new(
                format!("{} {}_steps_per_s", setting.name(), method.name()),
                median(&rates),
                "steps/s",
            ));
        }
    }

    let mut out = Outputs::new(&args.out)?;
    out.csv("curves.csv", &curve_rows(&comparisons))?;
    let run_rows: Vec<RunRow> = runs
        .iter()
        .map(|r| RunRow {
            setting: r.setting.name(),
            method: r.method.name(),
            seed: r.seed,
            episodes: r.episodes.len(),
            steps: r.steps,
            updates: r.updates,
            seconds: r.seconds,
        })
        .collect();
    out.csv("runs.csv", &run_rows)?;
    out.csv("optimal.csv", &optimal_rows)?;
    out.write(
        "reward_machines.md",
        markdown(&comparisons, &optimal_rows, args).as_bytes(),
    )?;
    plot_curves(&out.add("reward_machines.png"), &comparisons)?;
    let files = out.into_files();
    Ok(Report {
        comparisons,
        figures,
        files,
    })
}

fn curve_rows(comparisons: &[Comparison]) -> Vec<CurveRow> {
    let mut rows = Vec::new();
    for c in comparisons {
        let mut ticks: Vec<f64> = c.ours.iter().chain(&c.published).map(|p| p.thousands).collect();
        ticks.sort_by(f64::total_cmp);
        ticks.dedup();
        for t in ticks {
            let find =
                |curve: &[CurvePoint]| curve.iter().find(|p| (p.thousands - t).abs() < 1e-9).map(|p| p.p);
            let (o, p) = (find(&c.ours), find(&c.published));
            rows.push(CurveRow {
                setting: c.setting.name(),
                method: c.method.name(),
                thousand_steps: t,
                p25: o.map(|v| v[0]),
                p50: o.map(|v| v[1]),
                p75: o.map(|v| v[2]),
                published_p25: p.map(|v| v[0]),
                published_p50: p.map(|v| v[1]),
                published_p75: p.map(|v| v[2]),
            });
        }
    }
    rows
}

fn markdown(comparisons: &[Comparison], optimal: &[OptimalRow], args: &RewardMachinesArgs) -> String {
    let mut md = String::new();
    let _ = writeln!(
        md,
        "# Reward machines: the office world ({} seeds, {} steps per run)\n",
        args.seeds, args.steps
    );
    let _ = writeln!(
        md,
        "Median over seeds of the normalised reward per step (export_results.py's moving average), ours / published.\n"
    );
    let fmt = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.3}"));
    let ticks = [10.0, 25.0, 50.0, 99.0];
    table_head(
        &mut md,
        "setting | method | 10k steps | 25k | 50k | 99k | mean abs. median diff. | ticks inside published IQR | first median >= 0.9 (k steps)",
    );
    for c in comparisons {
        let mut cells = Vec::new();
        for t in ticks {
            let (o, p) = c.medians_at(t);
            cells.push(format!("{} / {}", fmt(o), fmt(p)));
        }
        let reach = |curve: &[CurvePoint]| {
            Comparison::first_reaching(curve, 0.9).map_or("-".to_string(), |t| format!("{t:.0}"))
        };
        let _ = writeln!(
            md,
            "| {} | {} | {} | {:.3} | {:.0}% | {} / {} |",
            c.setting.name(),
            c.method.name(),
            cells.join(" | "),
            c.mean_abs_median_difference(),
            100.0 * c.inside_published_band(),
            reach(&c.ours),
            reach(&c.published)
        );
    }
    let _ = writeln!(
        md,
        "\nThe normalisers (reward per step of the optimal policy under epsilon = 0.1):\n"
    );
    table_head(
        &mut md,
        "task | v*(start) | greedy steps | exact (ours) | per-episode sd | reference (Monte Carlo)",
    );
    for r in optimal {
        let _ = writeln!(
            md,
            "| {} | {:.4} | {} | {:.6} | {:.4} | {:.6} |",
            r.task, r.optimal_value_at_start, r.greedy_steps, r.arps_exact, r.arps_sd, r.arps_reference
        );
    }
    md
}

pub(crate) const COLOURS: [RGBColor; 4] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
];

/// Two panels (single task, four tasks): per method our median (solid) with its 25-75 band, and the
/// published median (dashed) with its band's edges (dotted).
fn plot_curves(path: &Path, comparisons: &[Comparison]) -> Result<(), ReproError> {
    Ok(render_png(path, (1600, 640), |root: &PlotArea<'_>| {
        root.fill(&WHITE)?;
        let panels = root.split_evenly((1, 2));
        for (panel, setting) in panels.iter().zip(Setting::ALL) {
            let title = match setting {
                Setting::Single => "office, single task t3",
                Setting::Multi => "office, four tasks",
            };
            let x_max = comparisons
                .iter()
                .flat_map(|c| c.ours.iter().chain(&c.published))
                .map(|p| p.thousands)
                .fold(1.0, f64::max);
            let mut chart = curve_chart(panel, title, 24, x_max)?;
            for (i, c) in comparisons.iter().filter(|c| c.setting == setting).enumerate() {
                let colour = COLOURS[i % COLOURS.len()];
                draw_median_band(&mut chart, &c.ours, colour, format!("{} (ours)", c.method.name()))?;
                chart
                    .draw_series(DashedLineSeries::new(
                        c.published.iter().map(|p| (p.thousands, p.p[1])),
                        8,
                        5,
                        colour.stroke_width(2),
                    ))?
                    .label(format!("{} (published)", c.method.name()))
                    .legend(move |(x, y)| {
                        PathElement::new(
                            vec![(x, y), (x + 8, y), (x + 14, y), (x + 24, y)],
                            colour.stroke_width(1),
                        )
                    });
                for edge in [0, 2] {
                    chart.draw_series(DashedLineSeries::new(
                        c.published.iter().map(|p| (p.thousands, p.p[edge])),
                        2,
                        4,
                        colour.mix(0.7).stroke_width(1),
                    ))?;
                }
            }
            draw_legend(&mut chart, SeriesLabelPosition::UpperLeft)?;
        }
        Ok(())
    })?)
}

/// The chart of a curve of [`CurvePoint`]s: thousands of steps by normalised reward per step.
pub(crate) type CurveChart<'a> = ChartContext<
    'a,
    BitMapBackend<'a>,
    Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
>;

/// The axes of normalised reward per step (0 to 1.1) against thousands of training steps, captioned.
pub(crate) fn curve_chart<'a>(
    area: &PlotArea<'a>,
    caption: &str,
    caption_size: u32,
    x_max: f64,
) -> Result<CurveChart<'a>, Box<dyn std::error::Error>> {
    let mut chart = ChartBuilder::on(area)
        .caption(caption, (FAMILY, caption_size))
        .margin(14)
        .margin_right(24)
        .x_label_area_size(50)
        .y_label_area_size(64)
        .build_cartesian_2d(0.0..x_max, 0.0..1.1)?;
    chart
        .configure_mesh()
        .x_desc("training steps (thousands)")
        .y_desc("normalised reward per step")
        .axis_desc_style((FAMILY, 17))
        .label_style((FAMILY, 14))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()?;
    Ok(chart)
}

/// Draws a curve's median (solid, labelled) over its 25-75 band.
pub(crate) fn draw_median_band(
    chart: &mut CurveChart<'_>,
    curve: &[CurvePoint],
    colour: RGBColor,
    label: String,
) -> robobo_report::DrawResult {
    let band: Vec<(f64, f64)> = curve
        .iter()
        .map(|p| (p.thousands, p.p[2]))
        .chain(curve.iter().rev().map(|p| (p.thousands, p.p[0])))
        .collect();
    chart.draw_series(std::iter::once(Polygon::new(band, colour.mix(0.15).filled())))?;
    chart
        .draw_series(LineSeries::new(
            curve.iter().map(|p| (p.thousands, p.p[1])),
            colour.stroke_width(2),
        ))?
        .label(label)
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], colour.stroke_width(2)));
    Ok(())
}

/// `robobo-lab repro reward-machines`: runs the study, prints the speed figures and the files.
pub fn run_cli(args: &RewardMachinesArgs) -> Result<(), ReproError> {
    let report = run_study(args)?;
    for figure in &report.figures {
        println!("{figure}");
    }
    for c in &report.comparisons {
        let (o, p) = c.medians_at(99.0);
        println!(
            "{} {}: median at 99k steps {} (published {}), mean |diff| {:.3}",
            c.setting.name(),
            c.method.name(),
            o.map_or("-".into(), |v| format!("{v:.3}")),
            p.map_or("-".into(), |v| format!("{v:.3}")),
            c.mean_abs_median_difference()
        );
    }
    for path in &report.files {
        println!("wrote {}", path.display());
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_export_keeps_the_references_quirks() {
        // Optimal 0.5 per step; a window of 2 episodes; three ticks of 1000 steps.
        // Episode 0: 400 steps paying 100 (0.25 per step, normalised 0.5): crosses no tick.
        // Episode 1: 700 steps paying 140 (normalised 0.4), ends at 1100: crosses tick 1 and files the
        //   average before it, 0.5, at index 0.
        // Episode 2: 900 steps paying 0, ends at 2000 exactly: added first, then the average (0.4 + 0) / 2
        //   filed at (2000 + 900) / 1000 - 1 = index 1.
        // Episode 3: 1000 steps, ends at 3000 exactly: filed at (3000 + 1000) / 1000 - 1 = 3, past the
        //   last tick (Python would raise there), dropped; tick 3 stays without a value.
        let episodes = [(400, 100.0), (700, 140.0), (900, 0.0), (1000, 0.0)];
        let out = export_run(&episodes, &[0.5], 2, 3);
        assert_eq!(out, vec![(0, 0.5), (1, 0.2)]);
        // The loop stops once steps + l (steps already advanced) reaches the last tick: after the second
        // episode (2000 + 1000) / 1000 = 3, so the last two episodes are never read (without the stop the
        // fourth would file a second value at index 2, and tick 3 would lose every run).
        let stopped = export_run(
            &[(1000, 0.0), (1000, 0.0), (600, 0.0), (1000, 500.0)],
            &[0.5],
            2,
            3,
        );
        assert_eq!(stopped, vec![(1, 0.0), (2, 0.0)]);
        let curve = export_curve(&[out.clone(), out], 3);
        assert_eq!(curve.len(), 2);
        assert_eq!(curve[0].p, [0.5, 0.5, 0.5]);
        assert_eq!(curve[1].thousands, 2.0);
    }

    #[test]
    fn published_summaries_parse() {
        for setting in Setting::ALL {
            for method in Method::ALL {
                let curve = parse_published(setting.published(method), "test").unwrap();
                assert_eq!(curve.len(), 99, "{} {}", setting.name(), method.name());
                assert_eq!(curve[0].thousands, 1.0);
                assert!(curve.iter().all(|p| p.p[0] <= p.p[1] && p.p[1] <= p.p[2]));
            }
        }
        assert!(parse_published("1.0\t0.5", "x.txt").is_err());
    }
}
