//! `robobo-lab merge` of grid slices: killed mid-copy and merged again, it ends byte for byte as an
//! uninterrupted merge; it refuses slices of other presets or code versions and names the missing runs.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::time::{Duration, Instant};

use crate::grid::{lab, preset, succeed};

/// Four runs of a few episodes: two slices of two runs.
const FOUR: &str = r#"(
    tasks: ["avoid", "collect"],
    rewards: [(machine: "ground_truth"), (machine: "observation")],
    seeds: 1,
    agent: "quick",
    episodes: {"avoid": 2, "collect": 2},
    eval_episodes: 1,
)"#;

/// Runs slice `shard` of the preset at `preset` into `out`.
fn slice(preset: &Path, shard: &str, out: &Path) {
    succeed(
        lab()
            .args(["grid", "--jobs", "2", "--shard", shard, "--preset"])
            .arg(preset)
            .arg("--out")
            .arg(out),
    );
}

/// Every file under `dir` by relative path, with its bytes.
fn tree(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    let mut files = BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(at) = stack.pop() {
        for entry in std::fs::read_dir(&at).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                stack.push(path);
            } else {
                let bytes = std::fs::read(&path).unwrap();
                files.insert(path.strip_prefix(dir).unwrap().to_path_buf(), bytes);
            }
        }
    }
    files
}

/// The ids of the runs under `out/runs/` that have a `result.json`.
fn complete_runs(out: &Path) -> Vec<String> {
    let mut ids: Vec<String> = std::fs::read_dir(out.join("runs"))
        .map(|d| {
            d.flatten()
                .filter(|e| e.path().join("result.json").is_file())
                .map(|e| e.file_name().into_string().unwrap())
                .collect()
        })
        .unwrap_or_default();
    ids.sort();
    ids
}

fn merge(out: &Path, slices: &[&Path]) -> std::process::Command {
    let mut command = lab();
    command.arg("merge").arg("--out").arg(out).args(slices);
    command
}

/// A real `robobo-lab merge` child is killed with SIGKILL mid-copy, then merged again. The slices are made
/// big (a 24 MB file in every run directory, which merge copies like any other file) so that the copy
/// takes long enough to be killed in the middle reliably: the kill is sent as soon as the first run's
/// `result.json` is in place, while the other runs are being copied, and the test checks that it landed
/// there (some runs complete, some not) before merging again, retrying the whole attempt if the merge was
/// faster.
#[test]
fn a_merge_killed_mid_copy_and_merged_again_equals_an_uninterrupted_merge() {
    let temp = tempfile::tempdir().unwrap();
    let preset = preset(temp.path(), "four", FOUR);
    let (first, second) = (temp.path().join("first"), temp.path().join("second"));
    slice(&preset, "1/2", &first);
    slice(&preset, "2/2", &second);
    let padding: Vec<u8> = (0..24 << 20).map(|i: u32| (i % 253) as u8).collect();
    for slice in [&first, &second] {
        for id in complete_runs(slice) {
            std::fs::write(slice.join("runs").join(id).join("padding.bin"), &padding).unwrap();
        }
    }
    let whole = temp.path().join("whole");
    succeed(&mut merge(&whole, &[&first, &second]));
    assert_eq!(complete_runs(&whole).len(), 4);

    let mut interrupted = None;
    for attempt in 0..5 {
        let out = temp.path().join(format!("cut{attempt}"));
        let mut child = merge(&out, &[&first, &second])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        let deadline = Instant::now() + Duration::from_secs(60);
        while complete_runs(&out).is_empty() && child.try_wait().unwrap().is_none() {
            assert!(Instant::now() < deadline, "no run was copied within a minute");
            std::thread::sleep(Duration::from_millis(1));
        }
        child.kill().unwrap(); // SIGKILL: no clean-up runs
        child.wait().unwrap();
        if complete_runs(&out).len() < 4 {
            interrupted = Some(out);
            break;
        }
    }
    let cut = interrupted.expect("five merges in a row finished copying before the kill");
    let complete = complete_runs(&cut);
    assert!(!complete.is_empty() && complete.len() < 4, "{complete:?}");
    assert_ne!(tree(&cut), tree(&whole), "the killed merge is incomplete");

    let output = succeed(&mut merge(&cut, &[&first, &second]));
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(
        stdout.contains(&format!(
            "merged 4 runs into {} ({} copied now, {} already there)",
            cut.display(),
            4 - complete.len(),
            complete.len()
        )),
        "{stdout}"
    );
    let (merged, expected) = (tree(&cut), tree(&whole));
    assert_eq!(
        merged.keys().collect::<Vec<_>>(),
        expected.keys().collect::<Vec<_>>(),
        "the same files, no temporary left behind"
    );
    for (path, bytes) in &expected {
        assert!(merged[path] == *bytes, "{} differs", path.display());
    }
    // Merging once more changes nothing.
    let output = succeed(&mut merge(&cut, &[&first, &second]));
    assert!(String::from_utf8_lossy(&output.stdout).contains("(0 copied now, 4 already there)"));
    assert!(tree(&cut) == expected);
}

#[test]
fn merge_refuses_slices_of_other_grids_or_builds_and_names_the_missing_runs() {
    let temp = tempfile::tempdir().unwrap();
    let four = preset(temp.path(), "four", FOUR);
    // The same preset name with another episode count (in another directory) is another grid.
    std::fs::create_dir(temp.path().join("edited")).unwrap();
    let longer = preset(
        &temp.path().join("edited"),
        "four",
        &FOUR.replace(r#""collect": 2"#, r#""collect": 3"#),
    );
    let first = temp.path().join("first");
    slice(&four, "1/2", &first);
    let other = temp.path().join("other");
    slice(&longer, "2/2", &other);
    let fails = |command: &mut std::process::Command| {
        let output = command.output().unwrap();
        assert_eq!(output.status.code(), Some(1));
        String::from_utf8_lossy(&output.stderr).into_owned()
    };

    // One slice of two: the runs of the other are named, with the slice that should hold them.
    let out = temp.path().join("merged");
    assert_eq!(
        fails(&mut merge(&out, &[&first])),
        "error: the slices do not cover grid \"four\": 2 of its 4 runs are missing (rerun those slices, or \
         merge with --allow-missing):\n  avoid__observation__s0 (slice 2/2)\n  collect__observation__s0 \
         (slice 2/2)\n"
    );
    assert!(!out.exists(), "nothing is written when refusing");
    let output = succeed(merge(&out, &[&first]).arg("--allow-missing"));
    assert!(String::from_utf8_lossy(&output.stdout).contains("merged 2 runs"));
    assert!(
        String::from_utf8_lossy(&output.stderr)
            .contains("warning: 2 runs of the grid are missing:\n  avoid__observation__s0 (slice 2/2)")
    );

    let refused = fails(&mut merge(&temp.path().join("never"), &[&first, &other]));
    assert!(
        refused.contains(&format!(
            "{} and {} are not slices of one grid run by one code version (preset_sha256 \"",
            first.join("slice.json").display(),
            other.join("slice.json").display()
        )) && refused.contains("they were run from different presets or input files"),
        "{refused}"
    );

    // A slice whose manifest records another build (here: its commit edited) is refused too.
    let rebuilt = temp.path().join("rebuilt");
    let copy = |from: &Path, to: &Path| {
        for (path, bytes) in tree(from) {
            std::fs::create_dir_all(to.join(&path).parent().unwrap()).unwrap();
            std::fs::write(to.join(path), bytes).unwrap();
        }
    };
    copy(&first, &rebuilt);
    let manifest_path = rebuilt.join("slice.json");
    let mut manifest: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&manifest_path).unwrap()).unwrap();
    let commit = manifest["commit"].as_str().unwrap().to_string();
    manifest["commit"] = "0123456789abcdef0123456789abcdef01234567".into();
    std::fs::write(&manifest_path, serde_json::to_vec_pretty(&manifest).unwrap()).unwrap();
    let refused = fails(&mut merge(&temp.path().join("never"), &[&first, &rebuilt]));
    assert!(
        refused.contains(&format!(
            "(commit {commit:?} vs \"0123456789abcdef0123456789abcdef01234567\"): they were run by \
             different builds of robobo-lab"
        )),
        "{refused}"
    );
    // And so is the merged directory of one grid as the --out of another's merge.
    let refused = fails(&mut merge(&out, &[&other]));
    assert!(refused.contains("preset_sha256"), "{refused}");

    // A directory without a manifest says nothing about its grid.
    std::fs::remove_file(&manifest_path).unwrap();
    let refused = fails(&mut merge(&temp.path().join("never"), &[&first, &rebuilt]));
    assert!(
        refused.contains(&format!("{} has no slice.json", rebuilt.display())),
        "{refused}"
    );
    assert!(!temp.path().join("never").exists());
}

/// `grid --resume` into a slice's directory with another `--shard` is refused, naming the shard it holds.
#[test]
fn a_slice_resumes_only_as_the_same_slice() {
    let temp = tempfile::tempdir().unwrap();
    let four = preset(temp.path(), "four", FOUR);
    let first = temp.path().join("first");
    slice(&four, "1/2", &first);
    let output = lab()
        .args(["grid", "--resume", "--shard", "2/2", "--preset"])
        .arg(&four)
        .arg("--out")
        .arg(&first)
        .output()
        .unwrap();
    assert_eq!(output.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        stderr.ends_with(&format!(
            "\nerror: {} holds slice 1/2 of this grid, not 2/2: resume it with --shard 1/2\n",
            first.display()
        )),
        "{stderr}"
    );
}
