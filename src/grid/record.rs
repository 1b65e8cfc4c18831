//! What a run writes: a row per training episode (`episodes.csv`) and its result (`result.json`, written
//! last, so that a run with a result is a finished run).

use serde::{Deserialize, Serialize};

/// One training episode: the task's own metrics, which do not depend on the reward, then the learner's
/// figures, then the reward machine's per-episode statistics.
#[derive(Debug, Clone, PartialEq)]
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
    pub distance_travelled: f64,
    /// Path length travelled while not touching a wall or obstacle (m).
    pub distance_without_collision: f64,
    /// Food blocks collected.
    pub food_collected: u32,
    /// Whether the block was delivered.
    pub delivered: bool,
    /// The step at which the block was delivered, if it was.
    pub steps_to_deliver: Option<u32>,
    /// How the episode ended: `terminated:<reason>`, `truncated:<reason>`.
    pub end: String,
    /// The sum of the shaped rewards.
    pub shaped_return: f64,
    /// Epsilon at the episode's start.
    pub epsilon: f64,
    /// The mean training loss over the episode's gradient updates (NaN when none).
    pub mean_loss: f64,
    /// Wall time of the episode (ms).
    pub wall_ms: f64,
    /// Each reward term's sum over the episode, in the machine's term order.
    pub term_sums: Vec<f64>,
    /// Steps spent in each phase, in the machine's phase order.
    pub phase_steps: Vec<u32>,
}

/// The CSV header of `episodes.csv` for a machine with these term and phase names.
pub fn episode_header(term_names: &[String], phase_names: &[String]) -> Vec<String> {
    let fixed = [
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
        "wall_ms",
    ];
    fixed
        .iter()
        .map(|s| s.to_string())
        .chain(term_names.iter().map(|t| format!("term_{t}")))
        .chain(phase_names.iter().map(|p| format!("phase_steps_{p}")))
        .collect()
}

impl EpisodeRow {
    /// The row's fields as CSV cells, in [`episode_header`]'s order.
    pub fn cells(&self) -> Vec<String> {
        let mut cells = vec![
            self.episode.to_string(),
            self.seed.to_string(),
            self.steps.to_string(),
            format!("{}", self.task_metric),
            self.collisions.to_string(),
            format!("{}", self.distance_travelled),
            format!("{}", self.distance_without_collision),
            self.food_collected.to_string(),
            u8::from(self.delivered).to_string(),
            self.steps_to_deliver.map_or_else(String::new, |s| s.to_string()),
            self.end.clone(),
            format!("{}", self.shaped_return),
            format!("{}", self.epsilon),
            format!("{}", self.mean_loss),
            format!("{:.3}", self.wall_ms),
        ];
        cells.extend(self.term_sums.iter().map(|v| format!("{v}")));
        cells.extend(self.phase_steps.iter().map(|v| v.to_string()));
        cells
    }
}

/// Renders rows as CSV text with the header.
pub fn episodes_csv(header: &[String], rows: &[EpisodeRow]) -> Result<Vec<u8>, csv::Error> {
    let mut writer = csv::Writer::from_writer(Vec::new());
    writer.write_record(header)?;
    for row in rows {
        writer.write_record(row.cells())?;
    }
    writer.into_inner().map_err(|e| csv::Error::from(e.into_error()))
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
}
