//! What every study does with its results: files written atomically into its output directory, listed
//! in the order written, and one run per thread in a pool of the size asked for. Errors are the
//! runner's (a file, a CSV table, the pool), which [`crate::ReproError`] wraps.

use std::path::{Path, PathBuf};

use robobo_runner::files::{csv_bytes, write_atomic};
use robobo_runner::{Error, Result};
use serde::Serialize;

/// The files of one study, written into one directory.
#[derive(Debug)]
pub(crate) struct Outputs {
    dir: PathBuf,
    files: Vec<PathBuf>,
}

impl Outputs {
    /// Files into `dir`, created when missing.
    pub(crate) fn new(dir: &Path) -> Result<Outputs> {
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
        Ok(Outputs {
            dir: dir.to_path_buf(),
            files: Vec::new(),
        })
    }

    /// Where a file called `name` goes (for a writer of its own, such as a plot), listed as written.
    pub(crate) fn add(&mut self, name: &str) -> PathBuf {
        let path = self.dir.join(name);
        self.files.push(path.clone());
        path
    }

    /// Writes `bytes` as `name`.
    pub(crate) fn write(&mut self, name: &str, bytes: &[u8]) -> Result<()> {
        let path = self.dir.join(name);
        write_atomic(&path, bytes)?;
        self.files.push(path);
        Ok(())
    }

    /// Writes `rows` as the CSV `name`, one column per field.
    pub(crate) fn csv<T: Serialize>(&mut self, name: &str, rows: &[T]) -> Result<()> {
        self.write(name, &csv_bytes(rows)?)
    }

    /// The files written, in order.
    pub(crate) fn into_files(self) -> Vec<PathBuf> {
        self.files
    }
}

/// A pool of `jobs` threads (at least 1), one run each.
pub(crate) fn thread_pool(jobs: usize) -> Result<rayon::ThreadPool> {
    rayon::ThreadPoolBuilder::new()
        .num_threads(jobs.max(1))
        .build()
        .map_err(|e| Error::Invalid(format!("cannot start {jobs} threads: {e}")))
}
