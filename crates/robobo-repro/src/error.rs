//! [`ReproError`], the studies' one error type, and the Markdown helper every study's report shares.

use std::fmt::Write as _;
use std::path::PathBuf;

use crate::grasp_mdp::GraspMdpError;

/// Why the study failed.
#[derive(Debug, thiserror::Error)]
pub enum ReproError {
    /// The grasp task file.
    #[error(transparent)]
    Task(#[from] robobo_sim::SimError),
    /// A reward machine file, or binding one.
    #[error(transparent)]
    Machine(#[from] reward_fsm::Error),
    /// A reward machine step.
    #[error("reward machine: {0}")]
    Step(#[from] reward_fsm::StepError),
    /// The grasp MDP.
    #[error(transparent)]
    Grasp(#[from] GraspMdpError),
    /// The learner.
    #[error("tabular learner: {0}")]
    Learner(#[from] agent::TabularError),
    /// Writing an output or drawing a plot.
    #[error(transparent)]
    Report(#[from] robobo_report::ReportError),
    /// Creating the output directory.
    #[error("{path}: {cause}")]
    Io {
        /// The directory.
        path: PathBuf,
        /// What the operating system said.
        cause: std::io::Error,
    },
    /// Invalid options.
    #[error("{0}")]
    Options(String),
    /// An output file could not be written.
    #[error(transparent)]
    Output(#[from] robobo_runner::files::FileError),
    /// A study run through the grid's runner (seed 001).
    #[error(transparent)]
    Runner(#[from] robobo_runner::Error),
    /// Inferring a reward machine, grounding its labels, or comparing two machines.
    #[error("reward inference: {0}")]
    Inference(#[from] reward_inference::Error),
    /// Playing an episode.
    #[error("agent: {0}")]
    Agent(#[from] agent::Error),
    /// Composing a task with a machine.
    #[error(transparent)]
    Compose(#[from] robobo_compose::Error),
}

/// Writes a Markdown table's header row and its separator: `columns` are separated by ` | `.
pub(crate) fn table_head(md: &mut String, columns: &str) {
    let count = columns.split(" | ").count();
    let _ = writeln!(md, "| {columns} |");
    let _ = writeln!(md, "|{}", " --- |".repeat(count));
}
