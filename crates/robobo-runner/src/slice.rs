//! A grid slice's manifest, `slice.json`: which grid it is a slice of, which code ran it, which runs it
//! holds. `grid` writes it into its output directory before the first run; `merge` refuses slices whose
//! manifests disagree and names the runs that no slice holds.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use super::plan::{Shard, runs_of};
use super::run::Validated;
use crate::error::{Error, Result};

/// The manifest's file name in a grid's output directory.
pub const SLICE_FILE: &str = "slice.json";

/// Which code ran a grid slice, as its manifest records it: a crate version and a git commit (with
/// `-dirty` when tracked code differed from it; empty when unknown). The `robobo-lab` binary records its
/// own build's commit; [`CodeVersion::of_runner`] is this library's version with no commit.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CodeVersion {
    /// The crate version, e.g. `0.1.0`.
    pub version: String,
    /// The git commit, possibly with `-dirty`; empty when not built from git.
    pub commit: String,
}

impl CodeVersion {
    /// A version `version` built from git commit `commit` (empty when unknown).
    pub fn new(version: impl Into<String>, commit: impl Into<String>) -> Self {
        Self {
            version: version.into(),
            commit: commit.into(),
        }
    }

    /// This crate's version, with no commit.
    pub fn of_runner() -> Self {
        Self::new(env!("CARGO_PKG_VERSION"), "")
    }
}

impl std::fmt::Display for CodeVersion {
    /// As a person reads it: `0.1.0 (git 1a2b3c4d5e6f)`, or `0.1.0 (not built from git)`.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.commit.is_empty() {
            write!(f, "{} (not built from git)", self.version)
        } else {
            write!(f, "{} (git {})", self.version, self.commit)
        }
    }
}

/// What `slice.json` says. Two slices belong to one grid when everything but `shard` and `runs` is equal.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SliceManifest {
    /// The preset's name (its file stem).
    pub preset: String,
    /// SHA-256 (hex) of the preset's content in canonical form (its parsed fields written back as RON),
    /// so that comments and layout do not count, every value does.
    pub preset_sha256: String,
    /// SHA-256 (hex) of the text of every task, reward machine and agent file the preset names, each with
    /// its kind and name: a slice trained on an edited task file is another grid.
    pub inputs_sha256: String,
    /// The crate version of the binary that ran the slice.
    pub version: String,
    /// The git commit of that binary ([`CodeVersion::commit`]).
    pub commit: String,
    /// Which slice, `K/N` (`1/1` for a whole or merged grid).
    pub shard: String,
    /// The ids of this slice's runs, in plan order.
    pub runs: Vec<String>,
    /// The ids of every run of the grid, in plan order.
    pub grid: Vec<String>,
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

impl SliceManifest {
    /// The manifest of shard `shard` of `grid`, run by `code`.
    pub fn new(grid: &Validated, shard: Shard, code: &CodeVersion) -> Self {
        let canonical = ron::to_string(&grid.preset.file).unwrap_or_default();
        let mut inputs = Sha256::new();
        for (kind, name, text) in grid.input_texts() {
            // Lengths delimit the fields, so no two different lists of files hash alike.
            for field in [kind, name, text] {
                inputs.update((field.len() as u64).to_le_bytes());
                inputs.update(field.as_bytes());
            }
        }
        let plan = runs_of(&grid.preset);
        SliceManifest {
            preset: grid.preset.name.clone(),
            preset_sha256: hex(&Sha256::digest(canonical)),
            inputs_sha256: hex(&inputs.finalize()),
            version: code.version.clone(),
            commit: code.commit.clone(),
            shard: shard.to_string(),
            runs: shard.select(plan.clone()).iter().map(|k| k.id()).collect(),
            grid: plan.iter().map(|k| k.id()).collect(),
        }
    }

    /// The manifest of the whole grid this slice belongs to: what a merged directory holds.
    pub fn whole(&self) -> Self {
        SliceManifest {
            shard: Shard::WHOLE.to_string(),
            runs: self.grid.clone(),
            ..self.clone()
        }
    }

    /// Reads `dir/slice.json`, `None` if there is none.
    pub fn read(dir: &Path) -> Result<Option<Self>> {
        let path = dir.join(SLICE_FILE);
        let bytes = match std::fs::read(&path) {
            Ok(bytes) => bytes,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(e) => return Err(Error::io(path, e)),
        };
        serde_json::from_slice(&bytes).map(Some).map_err(|e| Error::File {
            path,
            line: e.line(),
            column: e.column(),
            message: format!("not a slice manifest: {e}"),
        })
    }

    /// Writes `dir/slice.json` atomically.
    pub fn write(&self, dir: &Path) -> Result<()> {
        let json = serde_json::to_vec_pretty(self)
            .map_err(|e| Error::Invalid(format!("cannot write {SLICE_FILE}: {e}")))?;
        crate::files::write_atomic(&dir.join(SLICE_FILE), &json)?;
        Ok(())
    }

    /// The first field in which `self` and `other` are slices of different grids or of different code,
    /// as `field: this vs that`; `None` when they belong together.
    pub fn difference(&self, other: &SliceManifest) -> Option<String> {
        let fields = [
            ("preset", &self.preset, &other.preset),
            ("preset_sha256", &self.preset_sha256, &other.preset_sha256),
            ("inputs_sha256", &self.inputs_sha256, &other.inputs_sha256),
            ("version", &self.version, &other.version),
            ("commit", &self.commit, &other.commit),
        ];
        for (field, a, b) in fields {
            if a != b {
                return Some(format!("{field} {a:?} vs {b:?}"));
            }
        }
        (self.grid != other.grid).then(|| "the grid's run ids".to_string())
    }

    /// Errors unless `other` (read from `other_path`) is a slice of the same grid run by the same code as
    /// `self` (read from `path`), naming the field that differs and what it means.
    pub fn check_same_grid(&self, path: &Path, other: &SliceManifest, other_path: &Path) -> Result<()> {
        match self.difference(other) {
            None => Ok(()),
            Some(difference) => Err(Error::Invalid(format!(
                "{} and {} are not slices of one grid run by one code version ({difference}): \
                 {}; rerun the odd slice with the same preset, input files and binary",
                path.display(),
                other_path.display(),
                if difference.starts_with("version") || difference.starts_with("commit") {
                    "they were run by different builds of robobo-lab"
                } else {
                    "they were run from different presets or input files"
                }
            ))),
        }
    }
}

/// `dir/slice.json`.
pub fn manifest_path(dir: &Path) -> PathBuf {
    dir.join(SLICE_FILE)
}
