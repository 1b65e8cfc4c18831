//! Writing a file whole or not at all, the one way every crate of the workspace writes its outputs.
//!
//! [`write_with`] streams into a temporary file in the target's directory, flushes it to disk
//! (`fsync`), renames it over the target and syncs the directory, so that a reader (or a resumed run
//! after a crash) sees the old file or the whole new one, never a torn half. The mechanism is the
//! `atomic-write-file` crate's; this crate adds what it leaves to its callers: when the final rename
//! fails, its temporary file stays behind (it marks the file finished before renaming), so here it is
//! removed; and [`remove_temporaries`] clears the temporaries of writes killed before their rename.
//! (Written here rather than in each crate: the simulator's images, the agent's checkpoint and the
//! runner's tables all need exactly this, and the three libraries may not depend on each other.)
//!
//! ```
//! # let dir = std::env::temp_dir().join(format!("atomic-files-doc-{}", std::process::id()));
//! # std::fs::create_dir_all(&dir).unwrap();
//! let path = dir.join("summary.csv");
//! atomic_files::write(&path, b"task,reward\n")?;
//! atomic_files::write_with(&path, |out| out.write_all(b"task,reward,mean\n"))?;
//! assert_eq!(std::fs::read(&path)?, b"task,reward,mean\n");
//! assert_eq!(atomic_files::remove_temporaries(&dir)?, 0);
//! # std::fs::remove_dir_all(&dir).unwrap();
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used, clippy::panic))]
#![deny(missing_docs)]

use std::ffi::OsStr;
use std::fs;
use std::io::{self, Write};
use std::path::{Path, PathBuf};

use atomic_write_file::AtomicWriteFile;

/// A file-system operation failed: which file, what was being done, and what the operating system (or
/// the encoder writing the file) said.
#[derive(Debug, thiserror::Error)]
#[error("{}: {operation} failed: {source}", path.display())]
pub struct FileError {
    /// The file or directory operated on.
    pub path: PathBuf,
    /// What was being done, e.g. `"rename the temporary file into place"`.
    pub operation: &'static str,
    /// The operating system's error.
    #[source]
    pub source: io::Error,
}

impl FileError {
    /// An error of `operation` on `path`.
    pub fn new(path: impl Into<PathBuf>, operation: &'static str, source: io::Error) -> Self {
        FileError {
            path: path.into(),
            operation,
            source,
        }
    }
}

/// Writes `path` atomically with what `write` puts into the temporary file (buffer it yourself if it
/// writes in small pieces). The parent directory must exist. On any failure, `write`'s own included,
/// the temporary file is removed and a previous `path` is left untouched.
///
/// # Errors
/// A [`FileError`] naming the file and the step that failed.
pub fn write_with(
    path: &Path,
    write: impl FnOnce(&mut dyn Write) -> io::Result<()>,
) -> Result<(), FileError> {
    // A dropped, uncommitted `AtomicWriteFile` removes its temporary file.
    let mut file =
        AtomicWriteFile::open(path).map_err(|e| FileError::new(path, "create the temporary file", e))?;
    write(&mut file).map_err(|e| FileError::new(path, "write the temporary file", e))?;
    commit(file, path)
}

/// Writes `contents` to `path` atomically (see [`write_with`]).
///
/// # Errors
/// A [`FileError`] naming the file and the step that failed.
pub fn write(path: &Path, contents: &[u8]) -> Result<(), FileError> {
    write_with(path, |out| out.write_all(contents))
}

/// Copies the file `from` to `to` atomically: `to` is absent (or its old self) or a whole copy, never a
/// torn one, even when the copying process is killed.
///
/// # Errors
/// A [`FileError`] naming the file and the step that failed.
pub fn copy(from: &Path, to: &Path) -> Result<(), FileError> {
    let mut source = fs::File::open(from).map_err(|e| FileError::new(from, "open the file to copy", e))?;
    let mut file =
        AtomicWriteFile::open(to).map_err(|e| FileError::new(to, "create the temporary file", e))?;
    io::copy(&mut source, &mut file).map_err(|e| FileError::new(to, "copy into the temporary file", e))?;
    commit(file, to)
}

/// Commits `file` over `path`; on failure removes the temporaries of `path` (a concurrent writer of the
/// same path may lose its temporary too: its own commit then fails with an error, never a torn file).
fn commit(file: AtomicWriteFile, path: &Path) -> Result<(), FileError> {
    file.commit().map_err(|e| {
        if let (Some(dir), Some(name)) = (path.parent(), path.file_name()) {
            let dir = if dir.as_os_str().is_empty() {
                Path::new(".")
            } else {
                dir
            };
            let prefix = format!(".{}.", name.to_string_lossy());
            for entry in fs::read_dir(dir).into_iter().flatten().flatten() {
                let entry_name = entry.file_name();
                if is_temporary(&entry_name) && entry_name.to_string_lossy().starts_with(&prefix) {
                    // Best effort: the rename's error is the one to report.
                    let _ = fs::remove_file(entry.path());
                }
            }
        }
        FileError::new(path, "sync and rename the temporary file into place", e)
    })
}

/// Creates `dir` and its parents if missing.
///
/// # Errors
/// A [`FileError`] naming `dir` when it cannot be created.
pub fn create_dir(dir: &Path) -> Result<(), FileError> {
    fs::create_dir_all(dir).map_err(|e| FileError::new(dir, "create the directory", e))
}

/// Removes the temporary files that an atomic write killed before its rename left in `dir` (hidden files
/// named `.<name>.<6 letters or digits>`, as `atomic-write-file` names them); a missing `dir` has none.
/// Only for a directory no other process is writing into at the same time. Returns how many were removed.
///
/// # Errors
/// A [`FileError`] when `dir` cannot be listed or a file removed.
pub fn remove_temporaries(dir: &Path) -> Result<usize, FileError> {
    let entries = match fs::read_dir(dir) {
        Ok(entries) => entries,
        Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(0),
        Err(e) => return Err(FileError::new(dir, "list the directory", e)),
    };
    let mut removed = 0;
    for entry in entries {
        let entry = entry.map_err(|e| FileError::new(dir, "list the directory", e))?;
        if is_temporary(&entry.file_name()) && entry.path().is_file() {
            fs::remove_file(entry.path())
                .map_err(|e| FileError::new(entry.path(), "remove a leftover temporary file", e))?;
            removed += 1;
        }
    }
    Ok(removed)
}

/// Whether `name` is that of an atomic write's temporary file: `.<name>.<suffix>`, the suffix 6 ASCII
/// letters or digits (`atomic-write-file`'s naming).
pub fn is_temporary(name: &OsStr) -> bool {
    let Some(rest) = name.to_str().and_then(|n| n.strip_prefix('.')) else {
        return false;
    };
    match rest.rsplit_once('.') {
        Some((base, suffix)) => {
            !base.is_empty() && suffix.len() == 6 && suffix.bytes().all(|b| b.is_ascii_alphanumeric())
        }
        None => false,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("atomic-files-{name}-{}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        fs::create_dir_all(&dir).unwrap();
        dir
    }

    fn entries(dir: &Path) -> Vec<String> {
        let mut names: Vec<String> = fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        names
    }

    #[test]
    fn replaces_the_file_and_leaves_no_temporary_behind() {
        let dir = scratch("replace");
        let path = dir.join("a.csv");
        write(&path, b"old").unwrap();
        write(&path, b"new contents").unwrap();
        assert_eq!(fs::read(&path).unwrap(), b"new contents");
        assert_eq!(entries(&dir), vec!["a.csv".to_string()]);
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_missing_directory_is_an_io_error_naming_the_file() {
        let dir = scratch("missing");
        let path = dir.join("no_such_dir").join("a.csv");
        let err = write(&path, b"x").unwrap_err();
        assert_eq!(err.operation, "create the temporary file");
        assert_eq!(err.path, path);
        assert!(err.to_string().contains("no_such_dir/a.csv"), "{err}");
        assert!(!dir.join("no_such_dir").exists());
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_failed_write_keeps_the_old_file_and_removes_the_temporary() {
        let dir = scratch("encode");
        let path = dir.join("image.png");
        write(&path, b"the old image").unwrap();
        let err = write_with(&path, |out| {
            out.write_all(b"half an ima")?;
            Err(io::Error::other("the encoder gave up"))
        })
        .unwrap_err();
        assert_eq!(err.operation, "write the temporary file");
        assert!(err.to_string().ends_with("the encoder gave up"), "{err}");
        assert_eq!(fs::read(&path).unwrap(), b"the old image");
        assert_eq!(entries(&dir), vec!["image.png".to_string()]);
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_failed_rename_keeps_the_old_target_and_removes_the_temporary() {
        let dir = scratch("rename");
        // Renaming a file over a non-empty directory fails on every platform.
        let target = dir.join("target");
        fs::create_dir(&target).unwrap();
        fs::write(target.join("keep"), b"k").unwrap();
        let err = write(&target, b"x").unwrap_err();
        assert_eq!(err.operation, "sync and rename the temporary file into place");
        assert_eq!(entries(&dir), vec!["target".to_string()]);
        assert_eq!(fs::read(target.join("keep")).unwrap(), b"k");
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_copy_is_whole_and_leftover_temporaries_are_removed() {
        let dir = scratch("copy");
        let (from, to) = (dir.join("weights.bin"), dir.join("copy.bin"));
        let bytes: Vec<u8> = (0..200_000u32).map(|i| (i % 251) as u8).collect();
        fs::write(&from, &bytes).unwrap();
        fs::write(&to, b"an older, shorter copy").unwrap();
        copy(&from, &to).unwrap();
        assert_eq!(fs::read(&to).unwrap(), bytes);
        // What a write killed before its rename leaves behind, beside hidden files that are not one.
        fs::write(dir.join(".copy.bin.Ab3dE9"), b"torn").unwrap();
        fs::write(dir.join(".keep"), b"k").unwrap();
        fs::write(dir.join(".keep.toolongname"), b"k").unwrap();
        assert_eq!(remove_temporaries(&dir).unwrap(), 1);
        assert_eq!(
            entries(&dir),
            [".keep", ".keep.toolongname", "copy.bin", "weights.bin"]
        );
        assert_eq!(remove_temporaries(&dir.join("absent")).unwrap(), 0);
        let err = copy(&dir.join("absent.bin"), &to).unwrap_err();
        assert!(
            err.to_string()
                .contains("absent.bin: open the file to copy failed"),
            "{err}"
        );
        assert_eq!(
            fs::read(&to).unwrap(),
            bytes,
            "a failed copy leaves the target alone"
        );
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn concurrent_writers_of_one_file_never_collide() {
        let dir = scratch("concurrent");
        let path = dir.join("shared.txt");
        std::thread::scope(|s| {
            for i in 0..8u8 {
                let path = &path;
                s.spawn(move || write(path, &[i; 1000]).unwrap());
            }
        });
        let contents = fs::read(&path).unwrap();
        assert_eq!(contents.len(), 1000);
        assert!(contents.iter().all(|&b| b == contents[0]), "a torn write");
        assert_eq!(entries(&dir), vec!["shared.txt".to_string()]);
        fs::remove_dir_all(&dir).unwrap();
    }
}
