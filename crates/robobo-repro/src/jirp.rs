//! `robobo-lab repro jirp`: the reward machine learned together with the policy (JIRP: Xu et al.,
//! "Joint Inference of Reward Machines and Policies for Reinforcement Learning", ICAPS 2020) on the
//! office world, against counterfactual learning on the true machine and Q-learning without one.
//!
//! The environment pays by one of the reference's office machines (`t3` by default: coffee and mail,
//! in either order, then the office; a decoration ends the episode), which the agent never sees: it
//! sees the cell, the labels of the cell it enters and the rewards. Three learners, each the reference's
//! tabular Q-learning (discount 0.9, epsilon 0.1, learning rate 0.5, q-init 2, 1,000-step episodes):
//!
//! - `jirp`: Q-learning with counterfactual experience (CRM) on the product of the world and the
//!   current hypothesis machine, which starts as one state paying 0 and never ending. An episode whose
//!   rewards or end the hypothesis does not explain is a counterexample; the machine is inferred again
//!   from all the counterexamples so far ([`reward_inference::infer`]: the fewest states consistent
//!   with them, staying put when no label holds), and a new Q-table is made for the new product: a
//!   state that is the same reward function as a state of the old hypothesis keeps its Q-values, every
//!   other starts at q-init (`--transfer false`: all start over).
//! - `crm`: CRM on the true machine, the ceiling.
//! - `ql`: Q-learning on the cell alone, paid by the environment: what learning without a machine
//!   does on a task whose reward depends on the history.
//!
//! After every episode the greedy policy is played once from the start (on copies, so training is
//! not disturbed): it is optimal when it collects the task's reward in as many steps as the optimal
//! policy takes ([`office::optimal_arps`]). Reported per run: the episode (and step) from which the
//! greedy policy is optimal to the end of training, and for `jirp` the hypotheses, the counterexamples,
//! the inference time and whether the final machine is equivalent to the true one (their product
//! searched with [`reward_inference::first_difference`], over the label sets the world emits, and over
//! all 256 label sets of the 8 propositions). Curves: the reference's normalised reward per step
//! ([`reward_machines::export_run`]), 25/50/75 percentiles over seeds.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use agent::{FiniteMdp, QLearner, QLearningConfig};
use plotters::prelude::*;
use rayon::prelude::*;
use reward_fsm::Machine;
use reward_inference::{Episode, InferenceOptions, Step};
use serde::Serialize;

use super::office::{self, OfficeTask, PROPOSITIONS};
use super::reward_machines::{self, COLOURS, CurvePoint, GAMMA, curve_chart, draw_median_band};
use crate::error::{ReproError, table_head};
use crate::outputs::{Outputs, thread_pool};
use robobo_report::{PlotArea, draw_legend, quantile_sorted, render_png};
use robobo_runner::files::write_atomic;

/// `robobo-lab repro jirp`.
#[derive(Debug, Clone, clap::Args)]
pub struct JirpArgs {
    /// The office machine the environment pays by, hidden from the learners (t1, t2, t3, t4).
    #[arg(long, default_value = "t3")]
    pub task: String,
    /// Seeds per learner.
    #[arg(long, default_value_t = 20)]
    pub seeds: u64,
    /// Environment steps per run.
    #[arg(long, default_value_t = 100_000)]
    pub steps: u64,
    /// Seconds one inference may take; when it runs out the hypothesis is kept and the next
    /// counterexample tries again.
    #[arg(long, default_value_t = 60.0)]
    pub inference_limit: f64,
    /// Episodes between inferences: the counterexamples found meanwhile are added together (1: infer
    /// after every counterexample).
    #[arg(long, default_value_t = 1)]
    pub infer_every: usize,
    /// Whether hypotheses stay in their state on a step without a label (the JIRP literature's
    /// assumption; reward-inference's `stay_on_empty`). Without it the smallest machine explaining the
    /// counterexamples often counts empty steps.
    #[arg(long, default_value_t = true, action = clap::ArgAction::Set)]
    pub stay_on_empty: bool,
    /// Whether a state of a new hypothesis that is the same reward function as a state of the old one
    /// (over the world's label sets) keeps that state's Q-values; otherwise the table starts over.
    #[arg(long, default_value_t = true, action = clap::ArgAction::Set)]
    pub transfer: bool,
    /// Worker threads, one run each.
    #[arg(long, default_value_t = 1)]
    pub jobs: usize,
    /// Where `jirp.md`, `curves.csv`, `runs.csv`, `hypotheses.csv`, `jirp.png` and the final machines
    /// (`machines/seed<N>.ron`) go.
    #[arg(long, default_value = "runs/jirp")]
    pub out: PathBuf,
}

/// The three learners.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Learner {
    /// The machine inferred from counterexamples, with CRM on it.
    Jirp,
    /// CRM on the true machine.
    Crm,
    /// Q-learning on the cell alone.
    Ql,
}

impl Learner {
    /// All three, in the report's order.
    pub const ALL: [Learner; 3] = [Learner::Jirp, Learner::Crm, Learner::Ql];

    /// The name in the files.
    pub fn name(self) -> &'static str {
        match self {
            Learner::Jirp => "jirp",
            Learner::Crm => "crm-true-machine",
            Learner::Ql => "ql-no-machine",
        }
    }
}

/// One inference of a JIRP run.
#[derive(Debug, Clone, PartialEq)]
pub struct Hypothesis {
    /// The episode (from 0) whose counterexample triggered it.
    pub episode: usize,
    /// Environment steps taken by then.
    pub steps: u64,
    /// Counterexamples it was inferred from.
    pub counterexamples: usize,
    /// Their steps.
    pub counterexample_steps: usize,
    /// The states found, or `None` when the time limit ran out (the hypothesis was kept).
    pub states: Option<usize>,
    /// The new hypothesis's states that kept the Q-values of an equivalent state of the old one.
    pub transferred: usize,
    /// Wall-clock seconds of the inference.
    pub seconds: f64,
}

/// One training run.
#[derive(Debug, Clone)]
pub struct JirpRun {
    /// The learner.
    pub learner: Learner,
    /// The seed.
    pub seed: u64,
    /// `(steps, return)` of every episode, in order.
    pub episodes: Vec<(u64, f64)>,
    /// Whether the greedy policy was optimal after each episode.
    pub greedy_optimal: Vec<bool>,
    /// Environment steps taken.
    pub steps: u64,
    /// The inferences (JIRP only).
    pub hypotheses: Vec<Hypothesis>,
    /// The final machine (JIRP only).
    pub machine: Option<Machine>,
    /// Wall time of the run, seconds.
    pub seconds: f64,
}

impl JirpRun {
    /// The episode (from 0) after which the greedy policy was optimal and stayed so to the end, if it
    /// was optimal at the end.
    pub fn optimal_from(&self) -> Option<usize> {
        if !self.greedy_optimal.last().copied().unwrap_or(false) {
            return None;
        }
        Some(self.greedy_optimal.iter().rposition(|&o| !o).map_or(0, |i| i + 1))
    }

    /// Environment steps taken up to the end of episode `episode`.
    pub fn steps_through(&self, episode: usize) -> u64 {
        self.episodes.iter().take(episode + 1).map(|e| e.0).sum()
    }
}

/// The initial hypothesis: one state, paying 0, never ending the episode.
fn trivial_machine() -> Result<Machine, ReproError> {
    Ok(Machine::from_ron_str(
        r#"Machine(name: "hypothesis", signals: {}, initial: "u0", phases: [Phase(name: "u0")])"#,
        "initial hypothesis",
    )?)
}

/// The label sets the office world emits: none, or one proposition.
fn world_label_sets() -> Vec<Vec<String>> {
    std::iter::once(Vec::new())
        .chain(PROPOSITIONS.iter().map(|p| vec![p.to_string()]))
        .collect()
}

/// The episode just played, as inference reads it.
fn counterexample(task: &OfficeTask) -> Episode {
    Episode::new(
        task.trace()
            .iter()
            .map(|s| Step {
                labels: s.label.map(|l| l.to_string()).into_iter().collect(),
                reward: s.reward,
                terminated: s.terminated,
            })
            .collect(),
    )
}

/// Whether the greedy policy of `learner` on `task` collects `reward` in `steps` steps from the start
/// (played on copies, so that neither the learner's streams nor the task's episode count move).
fn greedy_is_optimal(learner: &QLearner, task: &OfficeTask, steps: u64) -> Result<bool, ReproError> {
    let (mut learner, mut task) = (learner.clone(), task.clone());
    let mut state = task.reset(0)?;
    for _ in 0..steps {
        let step = task.step(learner.greedy(state)?)?;
        if step.done {
            break;
        }
        state = step.state;
    }
    let trace = task.trace();
    Ok(trace.len() as u64 == steps && trace.last().is_some_and(|s| s.terminated && s.reward > 0.0))
}

/// Gives every phase of `new` that is the same reward function as a phase of `old` (over `world`'s
/// label sets, from those phases on) that phase's Q-values, cell by cell; returns how many did.
fn transfer(
    old: &Machine,
    old_q: &QLearner,
    new: &Machine,
    new_q: &mut QLearner,
    world: &[Vec<String>],
) -> Result<usize, ReproError> {
    let (nu, nv) = (old.num_phases(), new.num_phases());
    let mut moved = 0;
    for v in 0..nv {
        let mut same = None;
        for u in 0..nu {
            if reward_inference::first_difference_from(new, old, [v, u], &PROPOSITIONS, world, 1e-9)?
                .is_none()
            {
                same = Some(u);
                break;
            }
        }
        let Some(u) = same else { continue };
        moved += 1;
        for cell in 0..office::CELLS {
            for a in 0..office::ACTIONS {
                if let Some(value) = old_q.q(cell * nu + u, a) {
                    new_q.set_q(cell * nv + v, a, value)?;
                }
            }
        }
    }
    Ok(moved)
}

/// A learner's Q-table seed for the `k`-th hypothesis of run `seed`.
fn learner_seed(seed: u64, k: usize) -> u64 {
    seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ (k as u64)
}

/// Trains one run.
pub fn run_one(
    learner: Learner,
    truth: &Machine,
    seed: u64,
    args: &JirpArgs,
    optimal_steps: u64,
) -> Result<JirpRun, ReproError> {
    let started = Instant::now();
    let config = QLearningConfig::default();
    let build = |machine: &Machine| -> Result<OfficeTask, ReproError> {
        match learner {
            Learner::Jirp => {
                OfficeTask::new(std::slice::from_ref(machine), GAMMA, true)?.with_hidden(truth, false)
            }
            Learner::Crm => {
                OfficeTask::new(std::slice::from_ref(truth), GAMMA, true)?.with_hidden(truth, false)
            }
            Learner::Ql => {
                OfficeTask::new(std::slice::from_ref(machine), GAMMA, false)?.with_hidden(truth, true)
            }
        }
    };
    let mut machine = trivial_machine()?;
    let mut task = build(&machine)?;
    let mut q = QLearner::new(task.num_states(), office::ACTIONS, config, learner_seed(seed, 0))?;
    let options = InferenceOptions {
        max_states: 16,
        time_limit: Some(Duration::from_secs_f64(args.inference_limit.max(0.001))),
        stay_on_empty: args.stay_on_empty,
        ..Default::default()
    };
    let mut run = JirpRun {
        learner,
        seed,
        episodes: Vec::with_capacity(4096),
        greedy_optimal: Vec::with_capacity(4096),
        steps: 0,
        hypotheses: Vec::new(),
        machine: None,
        seconds: 0.0,
    };
    let mut counterexamples: Vec<Episode> = Vec::new();
    let mut pending = 0usize;
    let world = world_label_sets();
    while run.steps < args.steps {
        let mut record = (0, 0.0);
        let training = match learner {
            Learner::Ql => q.train(&mut task, 1, |t, r| record = (r.steps, t.unshaped_return()))?,
            _ => q.train_counterfactual(&mut task, 1, |t, r| record = (r.steps, t.unshaped_return()))?,
        };
        run.steps += training.steps;
        run.episodes.push(record);
        if learner == Learner::Jirp && !task.explained() {
            counterexamples.push(counterexample(&task));
            pending += 1;
        }
        if pending > 0 && run.episodes.len().is_multiple_of(args.infer_every.max(1)) {
            pending = 0;
            let start = Instant::now();
            let inferred = match reward_inference::infer(&counterexamples, &PROPOSITIONS, &options) {
                Ok(inferred) => Some(inferred),
                Err(reward_inference::Error::TimeLimit { .. }) => None,
                Err(e) => return Err(e.into()),
            };
            run.hypotheses.push(Hypothesis {
                episode: run.episodes.len() - 1,
                steps: run.steps,
                counterexamples: counterexamples.len(),
                counterexample_steps: counterexamples.iter().map(|e| e.steps.len()).sum(),
                states: inferred.as_ref().map(|i| i.states()),
                transferred: 0,
                seconds: start.elapsed().as_secs_f64(),
            });
            if let Some(inferred) = inferred {
                let old = std::mem::replace(&mut machine, inferred.into_machine());
                task = build(&machine)?;
                let mut fresh = QLearner::new(
                    task.num_states(),
                    office::ACTIONS,
                    config,
                    learner_seed(seed, run.hypotheses.len()),
                )?;
                if args.transfer {
                    let moved = transfer(&old, &q, &machine, &mut fresh, &world)?;
                    if let Some(h) = run.hypotheses.last_mut() {
                        h.transferred = moved;
                    }
                }
                q = fresh;
            }
        }
        run.greedy_optimal
            .push(greedy_is_optimal(&q, &task, optimal_steps)?);
    }
    run.machine = (learner == Learner::Jirp).then_some(machine);
    run.seconds = started.elapsed().as_secs_f64();
    Ok(run)
}

/// How a JIRP run's final machine compares with the true one.
#[derive(Debug, Clone, PartialEq)]
struct Equivalence {
    /// Equivalent over the label sets the world emits.
    world: bool,
    /// Equivalent over all 256 label sets.
    all: bool,
    /// A shortest sequence of the world's label sets that tells them apart, written
    /// `e f g: learned 0 / true 1 (ends)`; empty when equivalent.
    difference: String,
}

fn equivalence(machine: &Machine, truth: &Machine) -> Result<Equivalence, ReproError> {
    let world = reward_inference::first_difference(machine, truth, &PROPOSITIONS, &world_label_sets(), 1e-9)?;
    let all = reward_inference::every_label_set(&PROPOSITIONS)?;
    let everywhere = reward_inference::first_difference(machine, truth, &PROPOSITIONS, &all, 1e-9)?;
    let output =
        |o: &reward_inference::Output| format!("{}{}", o.reward, if o.terminated { " (ends)" } else { "" });
    let difference = world.as_ref().map_or(String::new(), |d| {
        let sets: Vec<String> = d
            .label_sets
            .iter()
            .map(|s| if s.is_empty() { "-".to_string() } else { s.join("") })
            .collect();
        format!(
            "{}: learned {} / true {}",
            sets.join(" "),
            output(&d.first),
            output(&d.second)
        )
    });
    Ok(Equivalence {
        world: world.is_none(),
        all: everywhere.is_none(),
        difference,
    })
}

/// One row of `runs.csv`.
#[derive(Debug, Serialize)]
struct RunRow {
    learner: &'static str,
    seed: u64,
    episodes: usize,
    steps: u64,
    optimal_from_episode: Option<usize>,
    optimal_from_steps: Option<u64>,
    hypotheses: usize,
    inference_timeouts: usize,
    counterexamples: usize,
    final_states: Option<usize>,
    equivalent_on_world_label_sets: Option<bool>,
    equivalent_on_all_label_sets: Option<bool>,
    first_difference: Option<String>,
    inference_seconds: f64,
    seconds: f64,
}

/// One row of `hypotheses.csv`.
#[derive(Debug, Serialize)]
struct HypothesisRow {
    seed: u64,
    episode: usize,
    steps: u64,
    counterexamples: usize,
    counterexample_steps: usize,
    states: Option<usize>,
    seconds: f64,
}

/// One row of `curves.csv`.
#[derive(Debug, Serialize)]
struct CurveRow {
    learner: &'static str,
    thousand_steps: f64,
    p25: f64,
    p50: f64,
    p75: f64,
}

/// A learner's summary over its seeds.
#[derive(Debug, Clone, PartialEq)]
pub struct Summary {
    /// The learner.
    pub learner: Learner,
    /// Its curve.
    pub curve: Vec<CurvePoint>,
    /// Runs whose greedy policy was optimal at the end.
    pub optimal_runs: usize,
    /// Runs.
    pub runs: usize,
    /// The median over runs of the episode from which the greedy policy stays optimal (runs that never
    /// get there count as the last episode + 1, so the median is `None` when half of them never do).
    pub median_optimal_episode: Option<f64>,
    /// The same in environment steps.
    pub median_optimal_steps: Option<f64>,
    /// JIRP: the runs whose final machine is equivalent to the true one on the world's label sets, and
    /// on all label sets.
    pub equivalent: (usize, usize),
    /// JIRP: the runs whose greedy policy was optimal at the end with a machine that is not the true
    /// one (the policy never meets the label sequences that tell them apart).
    pub optimal_not_equivalent: usize,
    /// JIRP: the median number of states of the final machines.
    pub median_states: Option<f64>,
    /// JIRP: the median over runs of the hypotheses inferred.
    pub median_hypotheses: Option<f64>,
    /// JIRP: the median over runs of the total inference time, seconds.
    pub median_inference_seconds: Option<f64>,
    /// JIRP: the longest single inference of any run, seconds.
    pub max_inference_seconds: Option<f64>,
}

/// The median of the values, where `None` counts as larger than every value (a run that never got
/// there); `None` when those are at least half.
fn median_with_never(values: &[Option<f64>]) -> Option<f64> {
    let mut sorted: Vec<Option<f64>> = values.to_vec();
    // None after every value.
    sorted.sort_by(|a, b| match (a, b) {
        (Some(a), Some(b)) => a.total_cmp(b),
        _ => a.is_none().cmp(&b.is_none()),
    });
    let n = sorted.len();
    match n {
        0 => None,
        _ if n % 2 == 1 => sorted[n / 2],
        _ => Some((sorted[n / 2 - 1]? + sorted[n / 2]?) / 2.0),
    }
}

/// What the study produced.
#[derive(Debug)]
pub struct JirpReport {
    /// One per learner.
    pub summaries: Vec<Summary>,
    /// The files written.
    pub files: Vec<PathBuf>,
}

/// Runs the study: every run, the summaries, the files.
pub fn run_study(args: &JirpArgs) -> Result<JirpReport, ReproError> {
    if args.seeds == 0 || args.steps == 0 {
        return Err(ReproError::Options(
            "--seeds and --steps must be at least 1".into(),
        ));
    }
    let truth = office::office_machine(&args.task, None)?;
    let config = QLearningConfig::default();
    let optimal = office::optimal_arps(&truth, GAMMA, config.epsilon, config.max_episode_steps)?;
    robobo_runner::files::create_dir(&args.out.join("machines"))?;
    let jobs: Vec<(Learner, u64)> = Learner::ALL
        .iter()
        .flat_map(|&l| (0..args.seeds).map(move |s| (l, s)))
        .collect();
    let pool = thread_pool(args.jobs)?;
    let runs: Vec<JirpRun> = pool.install(|| {
        // One task per run: runs differ in length by 100x (JIRP's inferences), and rayon's default
        // pieces would leave a thread idle beside a piece of slow ones.
        jobs.par_iter()
            .with_max_len(1)
            .map(|&(l, s)| run_one(l, &truth, s, args, optimal.greedy_steps))
            .collect::<Result<_, _>>()
    })?;

    let max_length = args.steps.div_ceil(1000) as usize;
    let mut run_rows = Vec::new();
    let mut hypothesis_rows = Vec::new();
    let mut summaries = Vec::new();
    for learner in Learner::ALL {
        let of: Vec<&JirpRun> = runs.iter().filter(|r| r.learner == learner).collect();
        let exported: Vec<Vec<(usize, f64)>> = of
            .iter()
            .map(|r| reward_machines::export_run(&r.episodes, &[optimal.arps], 100, max_length))
            .collect();
        let mut equivalent = (0, 0);
        let mut optimal_not_equivalent = 0;
        let mut states = Vec::new();
        for run in &of {
            let eq = match &run.machine {
                Some(m) => Some(equivalence(m, &truth)?),
                None => None,
            };
            if let Some(e) = &eq {
                equivalent.0 += usize::from(e.world);
                equivalent.1 += usize::from(e.all);
                optimal_not_equivalent += usize::from(run.optimal_from().is_some() && !e.world);
            }
            if let Some(m) = &run.machine {
                states.push(m.num_phases() as f64);
                let path = args.out.join(format!("machines/seed{}.ron", run.seed));
                write_atomic(&path, reward_fsm_ron(m, run)?.as_bytes())?;
            }
            let from = run.optimal_from();
            run_rows.push(RunRow {
                learner: learner.name(),
                seed: run.seed,
                episodes: run.episodes.len(),
                steps: run.steps,
                optimal_from_episode: from,
                optimal_from_steps: from.map(|e| run.steps_through(e)),
                hypotheses: run.hypotheses.iter().filter(|h| h.states.is_some()).count(),
                inference_timeouts: run.hypotheses.iter().filter(|h| h.states.is_none()).count(),
                counterexamples: run.hypotheses.len(),
                final_states: run.machine.as_ref().map(Machine::num_phases),
                equivalent_on_world_label_sets: eq.as_ref().map(|e| e.world),
                equivalent_on_all_label_sets: eq.as_ref().map(|e| e.all),
                first_difference: eq.map(|e| e.difference),
                inference_seconds: run.hypotheses.iter().map(|h| h.seconds).fold(0.0, |a, b| a + b),
                seconds: run.seconds,
            });
            for h in &run.hypotheses {
                hypothesis_rows.push(HypothesisRow {
                    seed: run.seed,
                    episode: h.episode,
                    steps: h.steps,
                    counterexamples: h.counterexamples,
                    counterexample_steps: h.counterexample_steps,
                    states: h.states,
                    seconds: h.seconds,
                });
            }
        }
        let from: Vec<Option<usize>> = of.iter().map(|r| r.optimal_from()).collect();
        let jirp = learner == Learner::Jirp;
        let medians = |values: Vec<f64>| {
            let mut v = values;
            v.sort_by(f64::total_cmp);
            quantile_sorted(&v, 0.5)
        };
        summaries.push(Summary {
            learner,
            curve: reward_machines::export_curve(&exported, max_length),
            optimal_runs: from.iter().filter(|f| f.is_some()).count(),
            runs: of.len(),
            median_optimal_episode: median_with_never(
                &from.iter().map(|f| f.map(|e| e as f64)).collect::<Vec<_>>(),
            ),
            median_optimal_steps: median_with_never(
                &of.iter()
                    .zip(&from)
                    .map(|(r, f)| f.map(|e| r.steps_through(e) as f64))
                    .collect::<Vec<_>>(),
            ),
            equivalent,
            optimal_not_equivalent,
            median_states: if jirp { medians(states) } else { None },
            median_hypotheses: if jirp {
                medians(of.iter().map(|r| r.hypotheses.len() as f64).collect())
            } else {
                None
            },
            median_inference_seconds: if jirp {
                medians(
                    of.iter()
                        .map(|r| r.hypotheses.iter().map(|h| h.seconds).sum())
                        .collect(),
                )
            } else {
                None
            },
            max_inference_seconds: jirp.then(|| {
                of.iter()
                    .flat_map(|r| &r.hypotheses)
                    .map(|h| h.seconds)
                    .fold(0.0, f64::max)
            }),
        });
    }

    let mut out = Outputs::new(&args.out)?;
    let curve_rows: Vec<CurveRow> = summaries
        .iter()
        .flat_map(|s| {
            s.curve.iter().map(|p| CurveRow {
                learner: s.learner.name(),
                thousand_steps: p.thousands,
                p25: p.p[0],
                p50: p.p[1],
                p75: p.p[2],
            })
        })
        .collect();
    out.csv("curves.csv", &curve_rows)?;
    out.csv("runs.csv", &run_rows)?;
    out.csv("hypotheses.csv", &hypothesis_rows)?;
    out.write("jirp.md", markdown(&summaries, args, &optimal).as_bytes())?;
    plot_curves(&out.add("jirp.png"), &summaries, &args.task)?;
    let files = out.into_files();
    Ok(JirpReport { summaries, files })
}

/// A final machine's RON, headed by where it came from.
fn reward_fsm_ron(machine: &Machine, run: &JirpRun) -> Result<String, ReproError> {
    Ok(format!(
        "// The machine JIRP inferred on the office world, seed {}, after {} counterexamples.\n{}",
        run.seed,
        run.hypotheses.len(),
        machine.to_ron()?
    ))
}

fn markdown(summaries: &[Summary], args: &JirpArgs, optimal: &office::Optimal) -> String {
    let mut md = String::new();
    let _ = writeln!(
        md,
        "# JIRP on the office world, task {} ({} seeds, {} steps per run)\n",
        args.task, args.seeds, args.steps
    );
    let _ = writeln!(
        md,
        "The optimal policy takes {} steps from the start. \"Optimal from\": the episode (and step) from \
         which the greedy policy collects the reward in that many steps to the end of training, median \
         over seeds (a run that never gets there counts as later than all; \"-\" when half never do).\n",
        optimal.greedy_steps
    );
    let fmt = |v: Option<f64>, digits: usize| v.map_or("-".to_string(), |v| format!("{v:.digits$}"));
    table_head(
        &mut md,
        "learner | runs optimal at the end | optimal from (episode) | optimal from (k steps) | median at 10k | 25k | 50k | 99k",
    );
    for s in summaries {
        let at = |t: f64| {
            s.curve
                .iter()
                .find(|p| (p.thousands - t).abs() < 1e-9)
                .map(|p| p.p[1])
        };
        let _ = writeln!(
            md,
            "| {} | {}/{} | {} | {} | {} | {} | {} | {} |",
            s.learner.name(),
            s.optimal_runs,
            s.runs,
            fmt(s.median_optimal_episode, 0),
            fmt(s.median_optimal_steps.map(|v| v / 1000.0), 1),
            fmt(at(10.0), 3),
            fmt(at(25.0), 3),
            fmt(at(50.0), 3),
            fmt(at(99.0), 3)
        );
    }
    if let Some(j) = summaries.iter().find(|s| s.learner == Learner::Jirp) {
        let _ = writeln!(
            md,
            "\nJIRP's machines: final states (median) {}; equivalent to the true machine on the world's \
             label sets (none or one proposition) in {}/{} runs, on all 256 label sets in {}/{}; \
             optimal at the end with a machine that is not the true one in {} runs (`runs.csv`, \
             `first_difference`: a shortest label sequence on which the two differ); hypotheses inferred per run (median) {}; inference time per run (median) {} s, longest \
             single inference {} s.",
            fmt(j.median_states, 0),
            j.equivalent.0,
            j.runs,
            j.equivalent.1,
            j.runs,
            j.optimal_not_equivalent,
            fmt(j.median_hypotheses, 0),
            fmt(j.median_inference_seconds, 2),
            fmt(j.max_inference_seconds, 2)
        );
    }
    md
}

/// One panel: per learner its median over seeds with the 25-75 band.
fn plot_curves(path: &Path, summaries: &[Summary], task: &str) -> Result<(), ReproError> {
    Ok(render_png(path, (1000, 640), |root: &PlotArea<'_>| {
        root.fill(&WHITE)?;
        let x_max = summaries
            .iter()
            .flat_map(|s| &s.curve)
            .map(|p| p.thousands)
            .fold(1.0, f64::max);
        let caption =
            format!("office, task {task}: JIRP against CRM on the true machine and plain Q-learning");
        let mut chart = curve_chart(root, &caption, 22, x_max)?;
        for (i, s) in summaries.iter().enumerate() {
            draw_median_band(
                &mut chart,
                &s.curve,
                COLOURS[i % COLOURS.len()],
                s.learner.name().to_string(),
            )?;
        }
        draw_legend(&mut chart, SeriesLabelPosition::LowerRight)
    })?)
}

/// `robobo-lab repro jirp`: runs the study, prints one line per learner and the files.
pub fn run_cli(args: &JirpArgs) -> Result<(), ReproError> {
    let report = run_study(args)?;
    for s in &report.summaries {
        println!(
            "{}: greedy policy optimal at the end in {}/{} runs, from episode {} (median)",
            s.learner.name(),
            s.optimal_runs,
            s.runs,
            s.median_optimal_episode.map_or("-".into(), |v| format!("{v:.0}"))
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

    fn args(steps: u64) -> JirpArgs {
        JirpArgs {
            task: "t1".into(),
            seeds: 1,
            steps,
            inference_limit: 60.0,
            infer_every: 1,
            stay_on_empty: true,
            transfer: true,
            jobs: 1,
            out: PathBuf::from("unused"),
        }
    }

    #[test]
    fn jirp_learns_the_coffee_task_and_its_machine() {
        // t1: coffee, then the office; a decoration ends the episode. 3 states as a Mealy machine.
        let truth = office::office_machine("t1", None).unwrap();
        let optimal = office::optimal_arps(&truth, GAMMA, 0.1, 1000).unwrap();
        let run = run_one(Learner::Jirp, &truth, 0, &args(40_000), optimal.greedy_steps).unwrap();
        assert!(!run.hypotheses.is_empty());
        // Every hypothesis explains the counterexamples it came from, so sizes never shrink.
        let sizes: Vec<usize> = run.hypotheses.iter().filter_map(|h| h.states).collect();
        assert!(sizes.windows(2).all(|w| w[0] <= w[1]), "{sizes:?}");
        let machine = run.machine.as_ref().unwrap();
        let eq = equivalence(machine, &truth).unwrap();
        assert!(eq.world && eq.difference.is_empty(), "{sizes:?}: {eq:?}");
        // The trivial machine differs from t1 first on a decoration, which ends the episode.
        let trivial = equivalence(&trivial_machine().unwrap(), &truth).unwrap();
        assert!(!trivial.world && !trivial.all);
        assert_eq!(trivial.difference, "n: learned 0 / true 0 (ends)");
        assert!(
            run.optimal_from().is_some(),
            "never optimal: {:?}",
            run.hypotheses
        );
        // The same seed gives the same run.
        let again = run_one(Learner::Jirp, &truth, 0, &args(40_000), optimal.greedy_steps).unwrap();
        assert_eq!(again.episodes, run.episodes);
        assert_eq!(again.greedy_optimal, run.greedy_optimal);
    }

    #[test]
    fn crm_on_the_true_machine_is_optimal_and_never_infers() {
        let truth = office::office_machine("t1", None).unwrap();
        let optimal = office::optimal_arps(&truth, GAMMA, 0.1, 1000).unwrap();
        let run = run_one(Learner::Crm, &truth, 3, &args(30_000), optimal.greedy_steps).unwrap();
        assert!(run.hypotheses.is_empty() && run.machine.is_none());
        assert!(run.optimal_from().is_some());
        // Q-learning on the cell alone is paid by the environment: it ends episodes where the true
        // machine does, so its returns are the environment's.
        let ql = run_one(Learner::Ql, &truth, 3, &args(5_000), optimal.greedy_steps).unwrap();
        assert!(ql.episodes.iter().all(|&(_, r)| r == 0.0 || r == 1.0));
    }

    #[test]
    fn the_study_writes_its_files_and_repeats_its_numbers() {
        let dir = tempfile::tempdir().unwrap();
        let args = JirpArgs {
            seeds: 2,
            out: dir.path().join("a"),
            ..args(3_000)
        };
        let report = run_study(&args).unwrap();
        let names: Vec<String> = report
            .files
            .iter()
            .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
            .collect();
        assert_eq!(
            names,
            ["curves.csv", "runs.csv", "hypotheses.csv", "jirp.md", "jirp.png"]
        );
        assert!(report.files.iter().all(|p| p.is_file()));
        assert!(
            args.out.join("machines/seed0.ron").is_file() && args.out.join("machines/seed1.ron").is_file()
        );
        let runs = std::fs::read_to_string(args.out.join("runs.csv")).unwrap();
        assert_eq!(runs.lines().count(), 1 + 3 * 2, "{runs}");
        assert_eq!(
            report.summaries.iter().map(|s| s.runs).collect::<Vec<_>>(),
            [2, 2, 2]
        );
        // The same seeds give the same curves and machines, on one thread or two.
        let again = JirpArgs {
            jobs: 2,
            out: dir.path().join("b"),
            ..args.clone()
        };
        run_study(&again).unwrap();
        for name in ["curves.csv", "hypotheses.csv", "machines/seed1.ron"] {
            let read = |d: &Path| {
                let text = std::fs::read_to_string(d.join(name)).unwrap();
                // hypotheses.csv ends each row with the seconds an inference took.
                text.lines()
                    .map(|l| {
                        if name == "hypotheses.csv" {
                            l.rsplit_once(',').unwrap().0.to_string()
                        } else {
                            l.to_string()
                        }
                    })
                    .collect::<Vec<_>>()
            };
            assert_eq!(read(&args.out), read(&again.out), "{name}");
        }
    }

    #[test]
    fn optimal_from_is_the_start_of_the_last_optimal_stretch() {
        let run = |greedy_optimal: Vec<bool>| JirpRun {
            learner: Learner::Ql,
            seed: 0,
            episodes: vec![(10, 0.0); greedy_optimal.len()],
            greedy_optimal,
            steps: 0,
            hypotheses: vec![],
            machine: None,
            seconds: 0.0,
        };
        assert_eq!(run(vec![false, true, false, true, true]).optimal_from(), Some(3));
        assert_eq!(run(vec![true, true]).optimal_from(), Some(0));
        assert_eq!(run(vec![true, false]).optimal_from(), None);
        assert_eq!(run(vec![false, true, false, true, true]).steps_through(3), 40);
        assert_eq!(median_with_never(&[Some(1.0), None, Some(3.0)]), Some(3.0));
        assert_eq!(median_with_never(&[Some(1.0), None, None]), None);
        assert_eq!(
            median_with_never(&[None, Some(4.0), Some(1.0), Some(2.0)]),
            Some(3.0)
        );
        assert_eq!(median_with_never(&[None, Some(4.0), Some(1.0), None]), None);
    }
}
