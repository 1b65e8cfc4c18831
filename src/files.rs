//! The runner's file helpers, one copy each: atomic writes and copies (a reader, or `--resume` after a
//! crash, sees either the old file or the whole new one, never a torn half), the recognition and removal
//! of a killed write's temporary files, and CSV tables from row structs.

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

use atomic_write_file::AtomicWriteFile;

/// A file-system operation failed: which file, what was being done, and what the operating system said.
#[derive(Debug, thiserror::Error)]
#[error("{}: {operation} failed: {source}", path.display())]
pub struct FileError {
    /// The file or directory operated on.
    pub path: PathBuf,
    /// What was being done, e.g. `"rename the temporary file into place"`.
    pub operation: &'static str,
    /// The operating system's error.
    #[source]
    pub source: std::io::Error,
}

impl FileError {
    fn new(path: impl Into<PathBuf>, operation: &'static str, source: std::io::Error) -> Self {
        FileError {
            path: path.into(),
            operation,
            source,
        }
    }
}

/// `rows` as CSV text, the header from the row type's field names (the csv crate's `serialize`): every
/// table the runner writes with a fixed set of columns goes through here.
pub fn csv_bytes<T: serde::Serialize>(rows: &[T]) -> Result<Vec<u8>, csv::Error> {
    let mut writer = csv::Writer::from_writer(Vec::new());
    for row in rows {
        writer.serialize(row)?;
    }
    writer.into_inner().map_err(|e| csv::Error::from(e.into_error()))
}

/// Writes `contents` to `path` atomically: into a temporary file in the same directory, flushed to disk
/// (`fsync`), then renamed over `path`, and the directory synced so that the rename survives a power
/// cut. The parent directory must exist. A failed write removes its temporary file and leaves any
/// previous `path` untouched.
///
/// The mechanism is the `atomic-write-file` crate's, which the libraries use for their own files too
/// (the agent's checkpoint, the simulator's PNG and GIF): one way of writing a file in the workspace.
///
/// ```
/// # let dir = std::env::temp_dir().join(format!("robobo-atomic-doc-{}", std::process::id()));
/// # std::fs::create_dir_all(&dir).unwrap();
/// let path = dir.join("summary.csv");
/// robobo_lab::files::write_atomic(&path, b"task,reward\n")?;
/// assert_eq!(std::fs::read(&path)?, b"task,reward\n");
/// # std::fs::remove_dir_all(&dir).unwrap();
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
///
/// # Errors
/// A [`FileError`] naming the file and the step that failed.
pub fn write_atomic(path: &Path, contents: &[u8]) -> Result<(), FileError> {
    // A dropped, uncommitted `AtomicWriteFile` removes its temporary file.
    let mut file =
        AtomicWriteFile::open(path).map_err(|e| FileError::new(path, "create the temporary file", e))?;
    file.write_all(contents)
        .map_err(|e| FileError::new(path, "write the temporary file", e))?;
    commit(file, path)
}

/// Commits `file` over `path`. `atomic-write-file` keeps its temporary file when the final rename fails
/// (it marks the file finished before renaming), so on failure the temporaries of `path` are removed
/// here: a failed write leaves nothing behind. (A concurrent writer of the same path may lose its
/// temporary too; its own commit then fails with an error, never a torn file.)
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

/// Copies the file `from` to `to` atomically, as [`write_atomic`] writes: the bytes are streamed into a
/// temporary file beside `to`, synced, and renamed over `to`, so that `to` is either absent (or its old
/// self) or a whole copy, never a torn one, even when the copying process is killed.
///
/// # Errors
/// A [`FileError`] naming the file and the step that failed.
pub fn copy_atomic(from: &Path, to: &Path) -> Result<(), FileError> {
    let mut source = fs::File::open(from).map_err(|e| FileError::new(from, "open the file to copy", e))?;
    let mut file =
        AtomicWriteFile::open(to).map_err(|e| FileError::new(to, "create the temporary file", e))?;
    std::io::copy(&mut source, &mut file)
        .map_err(|e| FileError::new(to, "copy into the temporary file", e))?;
    commit(file, to)
}

/// Removes the temporary files that an atomic write killed before its rename left in `dir` (hidden
/// files named `.<name>.<6 letters or digits>`, as `atomic-write-file` names them); a missing `dir` has
/// none. Only for a directory no other process is writing into at the same time. Returns how many were
/// removed.
///
/// # Errors
/// A [`FileError`] when `dir` cannot be listed or a file removed.
pub fn remove_temporaries(dir: &Path) -> Result<usize, FileError> {
    let entries = match fs::read_dir(dir) {
        Ok(entries) => entries,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(0),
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
pub(crate) fn is_temporary(name: &std::ffi::OsStr) -> bool {
    let Some(name) = name.to_str() else {
        return false;
    };
    let Some(rest) = name.strip_prefix('.') else {
        return false;
    };
    match rest.rsplit_once('.') {
        Some((base, suffix)) => {
            !base.is_empty() && suffix.len() == 6 && suffix.bytes().all(|b| b.is_ascii_alphanumeric())
        }
        None => false,
    }
}

/// Creates `dir` and its parents if missing.
pub(crate) fn create_dir(dir: &Path) -> Result<(), FileError> {
    fs::create_dir_all(dir).map_err(|e| FileError::new(dir, "create the directory", e))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::PathBuf;

    fn scratch(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("robobo-atomic-{name}-{}", std::process::id()));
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
        write_atomic(&path, b"old").unwrap();
        write_atomic(&path, b"new contents").unwrap();
        assert_eq!(fs::read(&path).unwrap(), b"new contents");
        assert_eq!(entries(&dir), vec!["a.csv".to_string()]);
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_missing_directory_is_an_io_error_naming_the_file() {
        let dir = scratch("missing");
        let path = dir.join("no_such_dir").join("a.csv");
        let err = write_atomic(&path, b"x").unwrap_err();
        let FileError {
            path: at, operation, ..
        } = &err;
        assert_eq!(*operation, "create the temporary file");
        assert_eq!(at, &path);
        assert!(err.to_string().contains("no_such_dir/a.csv"), "{err}");
        assert!(!dir.join("no_such_dir").exists());
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_failed_rename_keeps_the_old_target_and_removes_the_temporary() {
        let dir = scratch("rename");
        // Renaming a file over a non-empty directory fails on every platform.
        let target = dir.join("target");
        fs::create_dir(&target).unwrap();
        fs::write(target.join("keep"), b"k").unwrap();
        let err = write_atomic(&target, b"x").unwrap_err();
        assert!(matches!(
            err,
            FileError {
                operation: "sync and rename the temporary file into place",
                ..
            }
        ));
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
        copy_atomic(&from, &to).unwrap();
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
        let err = copy_atomic(&dir.join("absent.bin"), &to).unwrap_err();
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
                s.spawn(move || write_atomic(path, &[i; 1000]).unwrap());
            }
        });
        let contents = fs::read(&path).unwrap();
        assert_eq!(contents.len(), 1000);
        assert!(contents.iter().all(|&b| b == contents[0]), "a torn write");
        assert_eq!(entries(&dir), vec!["shared.txt".to_string()]);
        fs::remove_dir_all(&dir).unwrap();
    }
}
