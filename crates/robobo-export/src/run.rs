//! A trained run's directory as export reads it: `config.ron`, `result.json` and `checkpoint/`.

use std::path::{Path, PathBuf};

use serde::Deserialize;
use serde::de::IgnoredAny;

use crate::error::Error;

/// The fields of a run's `config.ron` an export needs (the runner writes more; the rest is ignored).
#[derive(Debug, Deserialize)]
pub(crate) struct RunConfig {
    pub id: String,
    pub task: String,
    pub reward: String,
    pub seed: u64,
    pub phase_observation: bool,
    #[serde(default)]
    pub deployable: bool,
    pub episodes: u32,
    pub task_file: String,
    pub task_text: String,
    pub machine_file: String,
    pub machine_text: String,
    pub agent: AgentConfig,
}

/// The agent settings' network shape.
#[derive(Debug, Deserialize)]
pub(crate) struct AgentConfig {
    #[serde(default)]
    pub conv_layers: Vec<IgnoredAny>,
    #[serde(default)]
    pub lstm: Option<IgnoredAny>,
    pub hidden_sizes: Vec<usize>,
}

/// The fields of `result.json` the manifest repeats.
#[derive(Debug, Deserialize)]
pub(crate) struct RunResult {
    pub metric: String,
    pub final_metric: f64,
}

/// The checkpoint's `agent.ron`: the shapes.
#[derive(Debug, Deserialize)]
pub(crate) struct CheckpointMeta {
    pub observation_len: usize,
    pub num_actions: usize,
}

/// A run directory's files, read and parsed.
pub(crate) struct RunFiles {
    pub dir: PathBuf,
    pub config: RunConfig,
    pub result: RunResult,
    pub meta: CheckpointMeta,
    /// `checkpoint/weights.safetensors`, whole.
    pub weights: Vec<u8>,
}

pub(crate) fn read_text(path: &Path) -> Result<String, Error> {
    std::fs::read_to_string(path).map_err(Error::io(path))
}

fn ron_file<T: for<'de> Deserialize<'de>>(path: &Path) -> Result<T, Error> {
    let text = read_text(path)?;
    ron::Options::default().from_str(&text).map_err(|e| Error::File {
        path: path.to_path_buf(),
        line: e.span.start.line,
        column: e.span.start.col,
        message: e.code.to_string(),
    })
}

impl RunFiles {
    pub(crate) fn read(dir: &Path) -> Result<RunFiles, Error> {
        let config = ron_file(&dir.join("config.ron"))?;
        let result_path = dir.join("result.json");
        let result = serde_json::from_str(&read_text(&result_path)?).map_err(|e| Error::File {
            path: result_path.clone(),
            line: e.line(),
            column: e.column(),
            message: e.to_string(),
        })?;
        let meta = ron_file(&dir.join("checkpoint").join("agent.ron"))?;
        let weights_path = dir.join("checkpoint").join("weights.safetensors");
        let weights = std::fs::read(&weights_path).map_err(Error::io(&weights_path))?;
        Ok(RunFiles {
            dir: dir.to_path_buf(),
            config,
            result,
            meta,
            weights,
        })
    }
}
