//! `export_policy`: a trained run's policy bundle (robobo-export), from Python.

use std::path::PathBuf;

use pyo3::exceptions::{PyOSError, PyValueError};
use pyo3::prelude::*;

/// Writes the policy bundle of a trained run.
///
/// The bundle (``manifest.json``, ``policy.npz``, ``robobo_policy.py``, ``calibrate_robobo.py``,
/// ``task.ron``, ``machine.ron``) acts on the course's ``IRobobo`` with numpy alone; see
/// ``crates/robobo-export/BUNDLE.md``. Unlike ``robobo-lab export`` it writes no ``reference.json``
/// (the run's greedy evaluation needs the learner, which this package does not build).
///
/// Args:
///     run_dir (str | os.PathLike): The run's directory, with ``config.ron``, ``result.json`` and
///         ``checkpoint/``, trained with ``deployable: true`` (``robobo-lab grid --preset deploy``).
///     out (str | os.PathLike): The bundle's directory, created if missing.
///
/// Returns:
///     list[str]: The paths of the files written.
///
/// Raises:
///     ValueError: The run cannot act from the course interface (the message names the run, the field
///         at fault and what to do), or one of its files does not parse (file:line:column).
///     OSError: A file is missing or cannot be written.
#[pyfunction]
pub fn export_policy(run_dir: PathBuf, out: PathBuf) -> PyResult<Vec<String>> {
    let code = format!("robobo_lab {}", env!("CARGO_PKG_VERSION"));
    match robobo_export::export(&run_dir, &out, &code) {
        Ok(exported) => Ok(exported.files.iter().map(|p| p.display().to_string()).collect()),
        Err(e @ robobo_export::Error::Io { .. }) => Err(PyOSError::new_err(e.to_string())),
        Err(e) => Err(PyValueError::new_err(e.to_string())),
    }
}
