//! Captures the code version for a grid slice's manifest (`slice.json`): the git commit the binary was
//! built from, with `-dirty` when tracked code differs from it, as `ROBOBO_LAB_GIT_COMMIT` (empty when the
//! source is not a git checkout or git is missing, e.g. a source tarball). `merge` refuses slices whose
//! crate version or commit differ.
//!
//! Written by hand rather than with a crate (vergen and friends pull in a dozen dependencies for two git
//! commands).

use std::path::Path;
use std::process::Command;

/// What the build depends on besides git's own files: any change here can change the code.
/// `scenarios` too: its files are compiled into the binary (`crates/robobo-compose/src/scenarios.rs`).
const CODE: [&str; 6] = [
    "src",
    "crates",
    "scenarios",
    "Cargo.toml",
    "Cargo.lock",
    "build.rs",
];

fn git(args: &[&str]) -> Option<String> {
    let output = Command::new("git").args(args).output().ok()?;
    if !output.status.success() {
        return None;
    }
    Some(String::from_utf8(output.stdout).ok()?.trim().to_string())
}

fn main() {
    for path in CODE {
        println!("cargo:rerun-if-changed={path}");
    }
    let commit = git(&["rev-parse", "HEAD"]).filter(|c| !c.is_empty());
    if let Some(commit) = &commit {
        // Rebuild when HEAD moves (a checkout, a commit) or the index changes (git add). In a worktree these
        // live under the common directory, which `--git-path` resolves.
        let mut watched = vec!["HEAD".to_string(), "index".to_string(), "packed-refs".to_string()];
        if let Some(reference) = git(&["symbolic-ref", "-q", "HEAD"]) {
            watched.push(reference);
        }
        for name in watched {
            if let Some(path) = git(&["rev-parse", "--git-path", &name])
                && Path::new(&path).exists()
            {
                println!("cargo:rerun-if-changed={path}");
            }
        }
        // `--no-optional-locks`: status must not refresh (rewrite) the index it is watched through, or every
        // build would rerun this script.
        let mut status = vec![
            "--no-optional-locks",
            "status",
            "--porcelain",
            "--untracked-files=no",
            "--",
        ];
        status.extend(CODE);
        let dirty = git(&status).is_some_and(|s| !s.is_empty());
        let version = if dirty {
            format!("{commit}-dirty")
        } else {
            commit.clone()
        };
        println!("cargo:rustc-env=ROBOBO_LAB_GIT_COMMIT={version}");
    } else {
        println!("cargo:rustc-env=ROBOBO_LAB_GIT_COMMIT=");
    }
}
