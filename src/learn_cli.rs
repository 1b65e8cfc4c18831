//! `robobo-lab learn-machine SIGNALS.csv --reward COLUMN --out FILE`: the smallest reward machine that
//! explains a CSV of labelled, rewarded steps (reward-inference), written as RON or in the reference's
//! text format.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use reward_inference::{Episode, InferenceOptions, Step};

use crate::signals_csv::{SignalsCsv, is_boolean};

/// `robobo-lab learn-machine`: the command line's arguments.
#[derive(Debug, clap::Args)]
pub struct LearnMachineArgs {
    /// The signals, one row per step: a header of column names, each cell a number or true/false (the
    /// CSV `trace` reads).
    pub signals: PathBuf,
    /// The column of each step's reward.
    #[arg(long, value_name = "COLUMN")]
    pub reward: String,
    /// The column that is true (non-zero) on the step on which the task ended the episode; a recording
    /// that stops without it is not an end of the task. Without it no step ends an episode.
    #[arg(long, value_name = "COLUMN")]
    pub terminated: Option<String>,
    /// Start a new episode on each row where this column is true (non-zero). An episode also starts
    /// after a terminated row.
    #[arg(long, value_name = "COLUMN")]
    pub reset_on: Option<String>,
    /// The label columns (the machine's signals), comma-separated; each must hold only 0/1 or
    /// true/false. Default: every such column other than --reward, --terminated and --reset-on.
    #[arg(long, value_name = "A,B,...", value_delimiter = ',')]
    pub labels: Option<Vec<String>>,
    /// Where the machine is written: `.ron` (reward-fsm's format) or `.txt` (the reference's text
    /// format, single-letter labels only). Nothing is written on an error.
    #[arg(long, value_name = "FILE")]
    pub out: PathBuf,
    /// The largest number of states tried.
    #[arg(long, value_name = "N", default_value_t = InferenceOptions::default().max_states,
          value_parser = parse_max_states)]
    pub max_states: usize,
    /// Give up after this many seconds of inference.
    #[arg(long, value_name = "SECONDS", value_parser = parse_seconds)]
    pub time_limit: Option<Duration>,
    /// Rewards within this tolerance (absolute below 1 in magnitude, relative above) are one reward; the
    /// machine pays the smallest of them.
    #[arg(long, value_name = "X", default_value_t = InferenceOptions::default().reward_tolerance,
          value_parser = parse_tolerance)]
    pub tolerance: f64,
    /// Only machines that stay in their state on a row where no label holds ("nothing happened changes
    /// nothing"); the fewest states of such a machine.
    #[arg(long)]
    pub stay_on_empty: bool,
}

/// A `--time-limit`: seconds, finite and not negative.
fn parse_seconds(text: &str) -> Result<Duration, String> {
    let seconds: f64 = text.parse().map_err(|_| format!("{text:?} is not a number"))?;
    Duration::try_from_secs_f64(seconds).map_err(|_| "the seconds must be a finite number >= 0".to_string())
}

/// A `--max-states`: at least 1.
fn parse_max_states(text: &str) -> Result<usize, String> {
    match text.parse() {
        Ok(0) => Err("a machine has at least 1 state".to_string()),
        Ok(n) => Ok(n),
        Err(_) => Err(format!("{text:?} is not a whole number")),
    }
}

/// A `--tolerance`: finite and not negative.
fn parse_tolerance(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(x) if x.is_finite() && x >= 0.0 => Ok(x),
        Ok(_) => Err("the tolerance must be a finite number >= 0".to_string()),
        Err(_) => Err(format!("{text:?} is not a number")),
    }
}

/// The file format `--out` asks for, by its extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Format {
    /// reward-fsm's RON.
    Ron,
    /// The reference implementation's text format.
    Reference,
}

impl Format {
    fn of(path: &Path) -> anyhow::Result<Format> {
        match path.extension().and_then(|e| e.to_str()) {
            Some("ron") => Ok(Format::Ron),
            Some("txt") => Ok(Format::Reference),
            _ => bail!(
                "--out {}: the file name must end in .ron (reward-fsm's format) or .txt (the reference's text format)",
                path.display()
            ),
        }
    }
}

/// The episodes read from a signals CSV, with the line of every step for error messages.
#[derive(Debug, Clone, PartialEq)]
pub struct Recorded {
    /// The label names (the machine's signals): in the order of `--labels`, else of the columns.
    pub labels: Vec<String>,
    /// The episodes, in file order.
    pub episodes: Vec<Episode>,
    /// Per episode, the file line of each step.
    pub lines: Vec<Vec<u64>>,
}

impl Recorded {
    /// The number of steps over all episodes.
    pub fn steps(&self) -> usize {
        self.episodes.iter().map(|e| e.steps.len()).sum()
    }
}

/// One row as read, before the label columns are known.
struct Row {
    line: u64,
    reward: f64,
    terminated: bool,
    reset: bool,
    /// Per candidate label column, whether it is true.
    labels: Vec<bool>,
}

/// Reads the episodes of the CSV at `path` as [`LearnMachineArgs`] describes: the label columns (given,
/// or every boolean column but the reward, termination and reset columns), the reward, the terminations;
/// an episode starts at the first row, after a terminated row, and on a `reset_on` row that is not
/// already an episode's first.
pub fn read_episodes(
    path: &Path,
    reward: &str,
    terminated: Option<&str>,
    reset_on: Option<&str>,
    labels: Option<&[String]>,
) -> anyhow::Result<Recorded> {
    let mut csv = SignalsCsv::open(path)?;
    let reward_column = csv.column("--reward", reward)?;
    let terminated_column = terminated
        .map(|name| csv.column("--terminated", name))
        .transpose()?;
    let reset_column = reset_on.map(|name| csv.column("--reset-on", name)).transpose()?;
    // The candidate label columns: those given (each must be boolean on every row), or every column but
    // the reward, termination and reset ones (those not boolean on every row are dropped at the end).
    let given = labels.is_some();
    let candidates: Vec<usize> = match labels {
        Some(names) => names
            .iter()
            .map(|name| csv.column("--labels", name))
            .collect::<Result<_, _>>()?,
        None => (0..csv.headers().len())
            .filter(|c| *c != reward_column && Some(*c) != terminated_column && Some(*c) != reset_column)
            .collect(),
    };
    let mut boolean = vec![true; candidates.len()];
    let mut rows = Vec::new();
    while csv.next_row()? {
        let flag = |column: Option<usize>| -> anyhow::Result<bool> {
            Ok(match column {
                Some(c) => csv.value(c)? != 0.0,
                None => false,
            })
        };
        let mut row = Row {
            line: csv.line(),
            reward: csv.value(reward_column)?,
            terminated: flag(terminated_column)?,
            reset: flag(reset_column)?,
            labels: Vec::with_capacity(candidates.len()),
        };
        for (k, &c) in candidates.iter().enumerate() {
            let cell = csv.cell(c);
            if !is_boolean(cell) {
                if given {
                    return Err(csv
                        .error(
                            c,
                            format!(
                                "--labels column {:?}: {cell:?} is not a boolean (0/1 or true/false)",
                                csv.headers()[c]
                            ),
                        )
                        .into());
                }
                boolean[k] = false;
            }
            row.labels.push(boolean[k] && csv.value(c)? == 1.0);
        }
        rows.push(row);
    }
    let kept: Vec<usize> = (0..candidates.len()).filter(|&k| boolean[k]).collect();
    let names: Vec<String> = kept
        .iter()
        .map(|&k| csv.headers()[candidates[k]].clone())
        .collect();
    if names.is_empty() && !given {
        bail!(
            "{}: no label columns: no column other than --reward, --terminated and --reset-on holds only 0/1 or \
             true/false (columns: {}); name the label columns with --labels",
            path.display(),
            csv.headers().join(", ")
        );
    }

    let mut recorded = Recorded {
        labels: names,
        episodes: Vec::new(),
        lines: Vec::new(),
    };
    let mut ended = true;
    for row in rows {
        let open = recorded.episodes.last().is_some_and(|e| !e.steps.is_empty());
        if ended || (row.reset && open) {
            recorded.episodes.push(Episode::default());
            recorded.lines.push(Vec::new());
        }
        let step = Step {
            labels: (kept.iter().zip(&recorded.labels))
                .filter(|&(&k, _)| row.labels[k])
                .map(|(_, name)| name.clone())
                .collect(),
            reward: row.reward,
            terminated: row.terminated,
        };
        ended = step.terminated;
        if let (Some(episode), Some(lines)) = (recorded.episodes.last_mut(), recorded.lines.last_mut()) {
            episode.steps.push(step);
            lines.push(row.line);
        }
    }
    Ok(recorded)
}

/// What `learn-machine` found, before anything is written.
#[derive(Debug, Clone)]
pub struct Learned {
    /// The machine file's text, in the format of `--out`.
    pub text: String,
    /// The machine's number of states.
    pub states: usize,
    /// The episodes and labels it was inferred from.
    pub recorded: Recorded,
    /// How long inference took.
    pub elapsed: Duration,
}

/// Reads the episodes and infers the machine, writing nothing.
pub fn learn(args: &LearnMachineArgs) -> anyhow::Result<Learned> {
    let format = Format::of(&args.out)?;
    let recorded = read_episodes(
        &args.signals,
        &args.reward,
        args.terminated.as_deref(),
        args.reset_on.as_deref(),
        args.labels.as_deref(),
    )?;
    let options = InferenceOptions {
        max_states: args.max_states,
        reward_tolerance: args.tolerance,
        time_limit: args.time_limit,
        stay_on_empty: args.stay_on_empty,
        ..InferenceOptions::default()
    };
    let start = Instant::now();
    let inferred =
        reward_inference::infer(&recorded.episodes, &recorded.labels, &options).map_err(|error| {
            let located = match locate(&error, &recorded) {
                Some(lines) => format!("{error} ({lines})"),
                None => error.to_string(),
            };
            anyhow::anyhow!("{}: {located}", args.signals.display())
        })?;
    let elapsed = start.elapsed();
    let text = match format {
        Format::Ron => inferred.to_ron().to_string(),
        Format::Reference => inferred
            .to_reference_text()
            .with_context(|| format!("--out {}", args.out.display()))?,
    };
    Ok(Learned {
        text,
        states: inferred.states(),
        recorded,
        elapsed,
    })
}

/// The file lines of the steps an inference error names, when it names some.
fn locate(error: &reward_inference::Error, recorded: &Recorded) -> Option<String> {
    let line = |episode: usize, step: usize| recorded.lines.get(episode)?.get(step).copied();
    match error {
        reward_inference::Error::Inconsistent {
            first, second, step, ..
        } => Some(format!(
            "episode {first}'s step {step} is line {}, episode {second}'s line {}",
            line(*first, *step)?,
            line(*second, *step)?
        )),
        reward_inference::Error::NonFiniteReward { episode, step, .. } => {
            Some(format!("line {}", line(*episode, *step)?))
        }
        _ => None,
    }
}

/// `learn-machine`: infers the machine, writes it to `--out` atomically and prints one line.
pub fn run_cli(args: &LearnMachineArgs) -> anyhow::Result<()> {
    let learned = learn(args)?;
    robobo_runner::files::write_atomic(&args.out, learned.text.as_bytes())?;
    let plural = |n: usize, one: &str, many: &str| format!("{n} {}", if n == 1 { one } else { many });
    println!(
        "{}: {} from {} ({}; labels {}), inferred in {:.3} s",
        args.out.display(),
        plural(learned.states, "state", "states"),
        plural(learned.recorded.episodes.len(), "episode", "episodes"),
        plural(learned.recorded.steps(), "step", "steps"),
        learned.recorded.labels.join(", "),
        learned.elapsed.as_secs_f64()
    );
    Ok(())
}
