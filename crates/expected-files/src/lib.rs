//! Test support for corpora of cases with expected texts: each case file `NAME.EXT` has a sibling
//! `NAME.expected` holding the exact text the code under test must give for it (an error message, as a
//! rule). The one copy of this check for every test binary of the workspace that has such a corpus.
//!
//! ```
//! # let dir = std::env::temp_dir().join(format!("expected-files-doc-{}", std::process::id()));
//! # std::fs::create_dir_all(&dir)?;
//! let case = dir.join("empty.ron");
//! std::fs::write(&case, "")?;
//! std::fs::write(dir.join("empty.expected"), "empty file\n")?;
//! let failures = expected_files::mismatches(&[case], |file| ("empty.ron".into(), "empty file".into()));
//! assert!(failures.is_empty(), "{failures:?}");
//! # std::fs::remove_dir_all(&dir)?;
//! # Ok::<(), std::io::Error>(())
//! ```

#![deny(missing_docs)]

use std::fs;
use std::path::{Path, PathBuf};

/// Compares, for every file of `cases`, the text `run` gives for it with the file's `.expected`
/// sibling (trailing whitespace of the expected file ignored). `run` returns the case's name, as the
/// report names it, and its actual text. A case without an `.expected` file gets a `.actual` file
/// written beside it, to review and rename. Returns one line per case that does not match (empty when
/// all do).
pub fn mismatches(cases: &[PathBuf], mut run: impl FnMut(&Path) -> (String, String)) -> Vec<String> {
    let mut failures = Vec::new();
    for file in cases {
        let (name, actual) = run(file);
        match fs::read_to_string(file.with_extension("expected")) {
            Ok(expected) if expected.trim_end() == actual => {}
            Ok(expected) => failures.push(format!(
                "{name}\n  expected: {}\n  actual:   {actual}",
                expected.trim_end()
            )),
            Err(_) => {
                let written = fs::write(file.with_extension("actual"), format!("{actual}\n"));
                let note = match written {
                    Ok(()) => "wrote .actual to review".to_string(),
                    Err(e) => format!("could not write .actual ({e})"),
                };
                failures.push(format!("{name}: no .expected file; {note}\n  actual:   {actual}"));
            }
        }
    }
    failures
}
