//! The CSV of recorded signals that `trace` and `learn-machine` read: a header of column names, one
//! row per step, each cell a number or `true` / `false` (surrounding spaces trimmed).

use std::path::{Path, PathBuf};

use robobo_runner::{Error, Result};

/// Reads one CSV cell as a signal value: a number, or `true` / `false` (`True` / `False`) as 1 and 0.
pub fn cell_value(cell: &str) -> Option<f64> {
    match cell {
        "true" | "True" => Some(1.0),
        "false" | "False" => Some(0.0),
        _ => cell.parse().ok(),
    }
}

/// Whether a cell reads as a boolean: `0`, `1` (or another spelling of those numbers, `1.0`), `true`,
/// `false`, `True`, `False`.
pub fn is_boolean(cell: &str) -> bool {
    matches!(cell_value(cell), Some(v) if v == 0.0 || v == 1.0)
}

/// A signals CSV opened for reading, one row at a time. Errors name the file and, for a cell, its
/// `file:line:column`.
pub struct SignalsCsv {
    path: PathBuf,
    reader: csv::Reader<std::fs::File>,
    headers: Vec<String>,
    record: csv::StringRecord,
}

impl SignalsCsv {
    /// Opens the CSV at `path` and reads its header.
    pub fn open(path: &Path) -> Result<SignalsCsv> {
        let invalid = |e: csv::Error| Error::Invalid(format!("{}: {e}", path.display()));
        let mut reader = csv::ReaderBuilder::new()
            .trim(csv::Trim::All)
            .from_path(path)
            .map_err(invalid)?;
        let headers = reader
            .headers()
            .map_err(invalid)?
            .iter()
            .map(str::to_string)
            .collect();
        Ok(SignalsCsv {
            path: path.to_path_buf(),
            reader,
            headers,
            record: csv::StringRecord::new(),
        })
    }

    /// The column names, in file order.
    pub fn headers(&self) -> &[String] {
        &self.headers
    }

    /// The index of the column `name`, which the option `flag` (e.g. `--reset-on`) names; an unknown
    /// name is an error listing the columns.
    pub fn column(&self, flag: &str, name: &str) -> Result<usize> {
        self.headers.iter().position(|h| h == name).ok_or_else(|| {
            Error::Invalid(format!(
                "{}: {flag} {name:?}: no such column (columns: {})",
                self.path.display(),
                self.headers.join(", ")
            ))
        })
    }

    /// Reads the next row; `false` at the end of the file.
    pub fn next_row(&mut self) -> Result<bool> {
        self.reader
            .read_record(&mut self.record)
            .map_err(|e| Error::Invalid(format!("{}: {e}", self.path.display())))
    }

    /// The line of the current row in the file (1-based; the header is line 1).
    pub fn line(&self) -> u64 {
        self.record.position().map_or(0, |p| p.line())
    }

    /// The current row's cell in column `column`, trimmed.
    pub fn cell(&self, column: usize) -> &str {
        self.record.get(column).unwrap_or_default()
    }

    /// The current row's value in column `column` (see [`cell_value`]).
    pub fn value(&self, column: usize) -> Result<f64> {
        let cell = self.cell(column);
        cell_value(cell).ok_or_else(|| {
            self.error(
                column,
                format!(
                    "column {:?}: {cell:?} is not a number (nor true/false)",
                    self.headers[column]
                ),
            )
        })
    }

    /// The current row's values of every column, into `out` (as long as the header).
    pub fn values(&self, out: &mut [f64]) -> Result<()> {
        for (column, value) in out.iter_mut().enumerate() {
            *value = self.value(column)?;
        }
        Ok(())
    }

    /// An error at the current row's `file:line:column` (column 0-based here, 1-based in the message).
    pub fn error(&self, column: usize, message: String) -> Error {
        Error::File {
            path: self.path.clone(),
            line: self.line() as usize,
            column: column + 1,
            message,
        }
    }
}
