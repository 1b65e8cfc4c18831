//! What a run writes: a row per training episode (`episodes.csv`) and its result (`result.json`, written
//! last, so that a run with a result is a finished run).

use serde::{Deserialize, Serialize};

use robobo_compose::EpisodeSummary;

/// One training episode, one row of `episodes.csv`: the task's own metrics, which do not depend on the
/// reward, then the learner's figures, then the reward machine's per-episode statistics.
///
/// The layout is wide: the fixed columns of [`EpisodeRow::FIXED_COLUMNS`], then one `term_<name>` column
/// per reward term and one `phase_steps_<name>` column per phase, in the machine's order (see
/// `episode_header`). `machine_return`, the machine's exact shaped return, is the sum of the `term_*`
/// columns and `bonus`, `terminal_reward` and `shaping` (to rounding); `shaped_return` is what the agent
/// learned from, the same rewards as `f32` summed in `f64`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EpisodeRow {
    /// 0-based episode index.
    pub episode: u32,
    /// The seed the episode was reset with.
    pub seed: u64,
    /// Agent steps taken.
    pub steps: u32,
    /// The task's primary metric (higher is better).
    pub task_metric: f64,
    /// Collisions with walls or obstacles.
    pub collisions: u32,
    /// Path length travelled (m).
    pub distance_travelled_m: f64,
    /// Path length travelled while not touching a wall or obstacle (m).
    pub distance_without_collision_m: f64,
    /// Food blocks collected.
    pub food_collected: u32,
    /// 1 if the block was delivered.
    pub delivered: u8,
    /// The step at which the block was delivered, if it was (empty otherwise).
    pub steps_to_deliver: Option<u32>,
    /// How the episode ended: `terminated:<reason>`, `truncated:<reason>`.
    pub end: String,
    /// The sum of the rewards the agent learned from (`f32`, summed in `f64`).
    pub shaped_return: f64,
    /// Epsilon at the episode's start.
    pub epsilon: f64,
    /// The mean training loss over the episode's gradient updates (NaN when none).
    pub mean_loss: f64,
    /// The Q-values' scale after the episode: the mean over the run's probe set of observations of the
    /// online network's `max_a Q(s, a)` (see [`crate::probe_set`]; NaN when no probe was taken).
    pub max_q: f64,
    /// The same for the target network.
    pub max_q_target: f64,
    /// The TD targets' scale: the mean over the episode's gradient updates of each batch's mean
    /// `|r + gamma max_a' Q_target(s', a')|` (`|r|` on terminated transitions; NaN when no update).
    pub td_target: f64,
    /// Wall time of the episode (ms).
    pub wall_ms: f64,
    /// The machine's exact shaped return (`f64`, everything included).
    pub machine_return: f64,
    /// The machine's bonuses (rule and on-enter) over the episode.
    pub bonus: f64,
    /// The machine's terminal reward.
    pub terminal_reward: f64,
    /// The machine's potential-based shaping rewards over the episode.
    pub shaping: f64,
    /// Each reward term's sum over the episode, in the machine's term order.
    pub term_sums: Vec<f64>,
    /// Steps spent in each phase, in the machine's phase order.
    pub phase_steps: Vec<u64>,
}

impl EpisodeRow {
    /// The columns before the per-term and per-phase ones, in field order.
    pub const FIXED_COLUMNS: [&'static str; 22] = [
        "episode",
        "seed",
        "steps",
        "task_metric",
        "collisions",
        "distance_travelled_m",
        "distance_without_collision_m",
        "food_collected",
        "delivered",
        "steps_to_deliver",
        "end",
        "shaped_return",
        "epsilon",
        "mean_loss",
        "max_q",
        "max_q_target",
        "td_target",
        "wall_ms",
        "machine_return",
        "bonus",
        "terminal_reward",
        "shaping",
    ];

    /// The row of training episode `episode`: what the agent reported, the Q-scale over the run's probe
    /// set after the episode (if taken), and what the task handed out at the episode's end.
    pub fn new(
        episode: u32,
        report: &agent::EpisodeReport,
        q_scale: Option<agent::QScale>,
        summary: &EpisodeSummary,
    ) -> Self {
        let (m, stats) = (&summary.metrics, &summary.machine);
        EpisodeRow {
            episode,
            seed: report.seed,
            steps: m.steps,
            task_metric: m.primary,
            collisions: m.collisions,
            distance_travelled_m: m.distance_travelled,
            distance_without_collision_m: m.distance_without_collision,
            food_collected: m.food_collected,
            delivered: u8::from(m.delivered),
            steps_to_deliver: m.steps_to_deliver,
            end: summary.end.to_string(),
            shaped_return: report.episode_return,
            epsilon: report.epsilon,
            mean_loss: report.mean_loss.unwrap_or(f64::NAN),
            max_q: q_scale.map_or(f64::NAN, |q| q.online),
            max_q_target: q_scale.map_or(f64::NAN, |q| q.target),
            td_target: report.mean_td_target.unwrap_or(f64::NAN),
            wall_ms: report.wall_time.as_secs_f64() * 1e3,
            machine_return: stats.reward,
            bonus: stats.bonus,
            terminal_reward: stats.terminal_reward,
            shaping: stats.shaping,
            term_sums: stats.term_sums.clone(),
            phase_steps: stats.phase_steps.clone(),
        }
    }
}

/// The CSV header of `episodes.csv` for a machine with these term and phase names: the fixed columns,
/// then `term_<name>` and `phase_steps_<name>` (the wide layout of [`EpisodeRow`]).
pub fn episode_header(term_names: &[String], phase_names: &[String]) -> Vec<String> {
    EpisodeRow::FIXED_COLUMNS
        .iter()
        .map(|s| s.to_string())
        .chain(term_names.iter().map(|t| format!("term_{t}")))
        .chain(phase_names.iter().map(|p| format!("phase_steps_{p}")))
        .collect()
}

/// Renders rows as CSV text with the header: the csv crate serialises each row (its `Vec` fields spread
/// over their columns), under the header of [`episode_header`].
pub fn episodes_csv(header: &[String], rows: &[EpisodeRow]) -> Result<Vec<u8>, csv::Error> {
    let mut writer = csv::WriterBuilder::new()
        .has_headers(false)
        .from_writer(Vec::new());
    writer.write_record(header)?;
    for row in rows {
        writer.serialize(row)?;
    }
    writer.into_inner().map_err(|e| csv::Error::from(e.into_error()))
}

/// The fixed columns of one row of a run's `episodes.csv`, read back (by header name, so the per-term
/// and per-phase columns, and columns added later, are skipped).
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct EpisodeFigures {
    /// 0-based episode index.
    pub episode: u32,
    /// Agent steps taken.
    pub steps: u32,
    /// The task's primary metric.
    pub task_metric: f64,
    /// The sum of the rewards the agent learned from.
    pub shaped_return: f64,
    /// The mean training loss (NaN when no update happened).
    pub mean_loss: f64,
    /// The online network's mean max-Q over the probe set; `None` when the file has no such column or
    /// the cell is empty.
    #[serde(default)]
    pub max_q: Option<f64>,
    /// The TD targets' scale; `None` when the file has no such column or the cell is empty.
    #[serde(default)]
    pub td_target: Option<f64>,
}

/// Reads the fixed columns of every row of the `episodes.csv` in run directory `dir`.
pub fn read_episodes(dir: &std::path::Path) -> crate::Result<Vec<EpisodeFigures>> {
    let path = dir.join("episodes.csv");
    let located = |e: csv::Error| {
        let line = e.position().map_or(0, |p| p.line() as usize);
        crate::Error::File {
            path: path.clone(),
            line,
            column: 1,
            message: e.to_string(),
        }
    };
    let mut reader = csv::Reader::from_path(&path).map_err(located)?;
    reader.deserialize().map(|row| row.map_err(located)).collect()
}

/// A finished run's result: its identity, the greedy evaluation after training, and the per-episode
/// training curve of the task metric (also in `episodes.csv`, repeated here so that a report needs one file
/// per run).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunResult {
    /// `<task>__<reward>__s<seed>`.
    pub id: String,
    /// The task's label.
    pub task: String,
    /// The reward variant's label.
    pub reward: String,
    /// The run's seed.
    pub seed: u64,
    /// The primary metric's name, e.g. `food_collected`.
    pub metric: String,
    /// The primary metric's unit.
    pub metric_unit: String,
    /// The primary metric of each training episode.
    pub training_metric: Vec<f64>,
    /// The primary metric of each greedy evaluation episode.
    pub eval_metric: Vec<f64>,
    /// The mean of `eval_metric`: the run's final task metric.
    pub final_metric: f64,
    /// Collisions per greedy evaluation episode (mean).
    pub eval_collisions: f64,
    /// Collisions of each greedy evaluation episode (agent steps in contact with a wall or obstacle).
    pub eval_collisions_per_episode: Vec<u32>,
    /// The step at which each greedy evaluation episode delivered the block, if it did.
    pub eval_steps_to_deliver: Vec<Option<u32>>,
    /// Training episodes.
    pub episodes: u32,
    /// Agent steps over all training episodes.
    pub total_steps: u64,
    /// Wall time of the whole run (s).
    pub wall_s: f64,
    /// Whether the task has a block to deliver (a target area): then `eval_steps_to_deliver` is a
    /// secondary metric. A results file without this field reads it as false: then the report counts
    /// deliveries for a task when any of its runs delivered.
    #[serde(default)]
    pub can_deliver: bool,
    /// Where the run's wall time went; `None` when the results file has no `time`.
    #[serde(default)]
    pub time: Option<robobo_report::TimeBreakdown>,
    /// The Q-scale after each training episode (`max_q` of `episodes.csv`; `null` where it was not
    /// finite); empty when the results file has no `max_q`.
    #[serde(default)]
    pub max_q: Vec<Option<f64>>,
    /// The task kind's secondary metric's name and unit, for a kind that has one (explore:
    /// `distance_without_collision`, `m`); absent otherwise.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub secondary_metric: Option<(String, String)>,
    /// That metric in each greedy evaluation episode (empty without one).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub eval_secondary: Vec<f64>,
}

impl RunResult {
    /// The run as the report takes it: plain data, the metric with its unit, the secondary metrics.
    pub fn series(&self) -> robobo_report::RunSeries {
        robobo_report::RunSeries {
            task: self.task.clone(),
            reward: self.reward.clone(),
            seed: self.seed,
            metric: robobo_report::Metric::new(&self.metric, &self.metric_unit),
            per_episode: self.training_metric.clone(),
            final_metric: self.final_metric,
            secondary: robobo_report::Secondary {
                collisions_per_episode: self.eval_collisions,
                can_deliver: self.can_deliver,
                steps_to_deliver: self.eval_steps_to_deliver.clone(),
                task_metric: self.secondary_metric.as_ref().map(|(name, unit)| {
                    let mean =
                        self.eval_secondary.iter().sum::<f64>() / self.eval_secondary.len().max(1) as f64;
                    (robobo_report::Metric::new(name, unit), mean)
                }),
            },
            time: self.time,
            max_q: self.max_q.clone(),
        }
    }
}
