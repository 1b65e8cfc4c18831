//! `robobo-lab slurm`: a grid as SLURM jobs. A job array runs the grid's slices (`grid --shard K/N
//! --resume`, one directory each under `DIR/slices/`), and a merge job that starts when every slice has
//! succeeded (`--dependency=afterok`) joins them into `DIR` and writes the report.
//!
//! The scripts are plain `sbatch` files, commented, under `DIR/slurm/`; `--submit` submits them with
//! `sbatch --parsable`, and a person can submit the same files by hand. A grid with more slices than the
//! site's `MaxArraySize` allows in one array is spread over several arrays (`slices-1.sbatch`,
//! `slices-2.sbatch`, ...), and the merge job waits for all of them.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;

use crate::error::{Error, Result};
use crate::files::write_atomic;

/// SLURM's own default `MaxArraySize`: array task ids 0 to 1000.
pub const SLURM_DEFAULT_MAX_ARRAY_SIZE: usize = 1001;

/// What the scripts run and how they ask SLURM for resources.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SlurmOptions {
    /// The preset's name, for job names and comments.
    pub preset_name: String,
    /// The preset file, absolute (the compute nodes read it from the shared file system).
    pub preset: PathBuf,
    /// Where the preset's names are looked up, absolute.
    pub scenarios: PathBuf,
    /// The grid's output directory, absolute: slices go to `out/slices/<K>/`, the merged grid to `out`.
    pub out: PathBuf,
    /// The `robobo-lab` binary the jobs run, absolute.
    pub binary: PathBuf,
    /// How many runs the grid has.
    pub runs: usize,
    /// How many slices (array tasks).
    pub tasks: usize,
    /// At most this many array tasks at once (`%M`); `None`: as many as SLURM allows.
    pub throttle: Option<usize>,
    /// The partition (`--partition`); `None`: the site's default.
    pub partition: Option<String>,
    /// The time limit of each job (`--time`, e.g. `2:00:00`); `None`: the partition's default.
    pub time: Option<String>,
    /// CPUs per slice (`--cpus-per-task`): runs at once in each slice, one thread each.
    pub cpus: usize,
    /// The largest array index plus one that the site allows (`MaxArraySize`).
    pub max_array_size: usize,
    /// Where `max_array_size` came from, for the scripts' comments.
    pub max_array_size_source: String,
}

/// One job array: slices `offset + 1 ..= offset + len` of the grid, as array tasks `0 .. len`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ArrayPart {
    /// How many slices come before this array's.
    pub offset: usize,
    /// How many tasks this array has.
    pub len: usize,
}

/// Cuts `tasks` slices into arrays of at most `max_array_size` tasks (ids `0 .. max_array_size`).
///
/// # Errors
/// When `tasks` or `max_array_size` is 0 (a site with `MaxArraySize=0` has no job arrays).
pub fn array_parts(tasks: usize, max_array_size: usize) -> Result<Vec<ArrayPart>> {
    if tasks == 0 {
        return Err(Error::Invalid("--tasks must be at least 1".into()));
    }
    if max_array_size == 0 {
        return Err(Error::Invalid(
            "MaxArraySize is 0: this SLURM has job arrays switched off; run slices with --shard K/N".into(),
        ));
    }
    Ok((0..tasks)
        .step_by(max_array_size)
        .map(|offset| ArrayPart {
            offset,
            len: max_array_size.min(tasks - offset),
        })
        .collect())
}

/// Reads `MaxArraySize` from `scontrol show config`'s output.
pub fn parse_max_array_size(config: &str) -> Option<usize> {
    config.lines().find_map(|line| {
        let (key, value) = line.split_once('=')?;
        (key.trim() == "MaxArraySize")
            .then(|| value.trim().parse().ok())
            .flatten()
    })
}

/// `MaxArraySize` of the cluster this runs on, if `scontrol show config` answers.
pub fn max_array_size_from_scontrol() -> Option<usize> {
    let output = Command::new("scontrol").args(["show", "config"]).output().ok()?;
    if !output.status.success() {
        return None;
    }
    parse_max_array_size(&String::from_utf8_lossy(&output.stdout))
}

/// `text` quoted for the shell: in single quotes, with any single quote closed, escaped and reopened.
fn quote(text: &Path) -> String {
    format!("'{}'", text.display().to_string().replace('\'', r"'\''"))
}

impl SlurmOptions {
    /// Errors on option values that SLURM would refuse or that would break the scripts.
    pub fn check(&self) -> Result<()> {
        if self.tasks == 0 || self.tasks > self.runs {
            return Err(Error::Invalid(format!(
                "--tasks {}: the grid {:?} has {} runs, so between 1 and {} slices",
                self.tasks, self.preset_name, self.runs, self.runs
            )));
        }
        if self.cpus == 0 {
            return Err(Error::Invalid("--cpus must be at least 1".into()));
        }
        if self.throttle == Some(0) {
            return Err(Error::Invalid("--throttle must be at least 1".into()));
        }
        for (flag, value) in [("--partition", &self.partition), ("--time", &self.time)] {
            if let Some(value) = value
                && (value.is_empty() || value.chars().any(|c| c.is_whitespace() || c.is_control()))
            {
                return Err(Error::Invalid(format!(
                    "{flag} {value:?}: a SLURM {} is one word",
                    &flag[2..]
                )));
            }
        }
        Ok(())
    }

    /// The `#SBATCH` lines both kinds of job share: partition, time.
    fn shared_directives(&self) -> String {
        let mut text = String::new();
        if let Some(partition) = &self.partition {
            let _ = writeln!(text, "#SBATCH --partition={partition}");
        }
        if let Some(time) = &self.time {
            let _ = writeln!(text, "#SBATCH --time={time}");
        }
        text
    }

    /// The `sbatch` script of array `part` (the `number`-th of `parts`).
    pub fn slice_script(&self, part: ArrayPart, number: usize, parts: usize) -> String {
        let (first, last) = (part.offset + 1, part.offset + part.len);
        let throttle = self.throttle.map_or_else(String::new, |m| format!("%{m}"));
        let logs = self.out.join("slurm").join("logs");
        let mut s = String::new();
        let _ = writeln!(s, "#!/bin/bash");
        let _ = writeln!(
            s,
            "# robobo-lab grid {:?} on SLURM: slices {first} to {last} of {} (job array {number} of {parts}), {} runs in all.",
            self.preset_name, self.tasks, self.runs
        );
        let _ = writeln!(s, "# Written by `robobo-lab slurm`. Submit by hand with");
        let _ = writeln!(s, "#   sbatch {}", quote(&self.script_path(number)));
        let _ = writeln!(
            s,
            "# and, once every array has been submitted, the merge with the job ids sbatch printed:"
        );
        let _ = writeln!(
            s,
            "#   sbatch --dependency=afterok:<id>[:<id>...] {}",
            quote(&self.merge_path())
        );
        let _ = writeln!(s, "#");
        let _ = writeln!(
            s,
            "# Array task i runs slice {} + i + 1 into {}/slices/<slice>/, {} run(s) at once (--cpus-per-task),",
            part.offset,
            self.out.display(),
            self.cpus
        );
        let _ = writeln!(
            s,
            "# one thread per run. With --resume, a task that is requeued (preemption, node failure) or"
        );
        let _ = writeln!(
            s,
            "# resubmitted keeps every run it finished (those with a result.json) and redoes only the others."
        );
        let _ = writeln!(
            s,
            "# Resubmit one failed task, e.g. task 2, with: sbatch --array=2 {}",
            quote(&self.script_path(number))
        );
        let _ = writeln!(
            s,
            "# (%{} in --array throttles: at most that many tasks run at once).",
            self.throttle.map_or_else(|| "M".to_string(), |m| m.to_string())
        );
        let _ = writeln!(
            s,
            "# Arrays hold at most {} tasks here (MaxArraySize, from {}).",
            self.max_array_size, self.max_array_size_source
        );
        let _ = writeln!(s, "#SBATCH --job-name=robobo-{}-slices", self.preset_name);
        let _ = writeln!(s, "#SBATCH --array=0-{}{throttle}", part.len - 1);
        let _ = writeln!(s, "#SBATCH --ntasks=1");
        let _ = writeln!(s, "#SBATCH --cpus-per-task={}", self.cpus);
        s.push_str(&self.shared_directives());
        let _ = writeln!(s, "#SBATCH --requeue");
        let _ = writeln!(s, "#SBATCH --output={}/slice-%A_%a.out", logs.display());
        let _ = writeln!(s, "set -euo pipefail");
        let _ = writeln!(s);
        let _ = writeln!(
            s,
            "# The slice comes from the task id alone, not from SLURM_ARRAY_TASK_MIN/COUNT as `--shard slurm`"
        );
        let _ = writeln!(
            s,
            "# would take it, so that `sbatch --array=2` on this file runs the same slice as task 2 did."
        );
        let _ = writeln!(
            s,
            "OFFSET={}   # slices in the arrays before this one",
            part.offset
        );
        let _ = writeln!(s, "SLICES={}   # slices of the whole grid", self.tasks);
        let _ = writeln!(s, "SLICE=$((OFFSET + SLURM_ARRAY_TASK_ID + 1))");
        let _ = writeln!(
            s,
            "export RAYON_NUM_THREADS=1   # one thread per run; --jobs runs them side by side"
        );
        let _ = writeln!(s, "exec {} grid \\", quote(&self.binary));
        let _ = writeln!(s, "  --preset {} \\", quote(&self.preset));
        let _ = writeln!(s, "  --scenarios {} \\", quote(&self.scenarios));
        let _ = writeln!(s, "  --out {}\"/$SLICE\" \\", quote(&self.out.join("slices")));
        let _ = writeln!(s, "  --shard \"$SLICE/$SLICES\" \\");
        let _ = writeln!(s, "  --resume \\");
        let _ = writeln!(s, "  --jobs \"${{SLURM_CPUS_PER_TASK:-1}}\"");
        s
    }

    /// The `sbatch` script of the merge job.
    pub fn merge_script(&self) -> String {
        let logs = self.out.join("slurm").join("logs");
        let mut s = String::new();
        let _ = writeln!(s, "#!/bin/bash");
        let _ = writeln!(
            s,
            "# robobo-lab grid {:?} on SLURM: joins the slices under {}/slices/ into {} and writes the report.",
            self.preset_name,
            self.out.display(),
            self.out.display()
        );
        let _ = writeln!(
            s,
            "# Written by `robobo-lab slurm`. Submit it after the slice arrays, to start when all succeeded:"
        );
        let _ = writeln!(
            s,
            "#   sbatch --dependency=afterok:<array job id>[:<id>...] {}",
            quote(&self.merge_path())
        );
        let _ = writeln!(
            s,
            "# merge refuses slices of another preset or code version, and names the runs no slice holds."
        );
        let _ = writeln!(
            s,
            "# It is resumable: after a failure or a requeue, running it again completes the same merge."
        );
        let _ = writeln!(s, "#SBATCH --job-name=robobo-{}-merge", self.preset_name);
        let _ = writeln!(s, "#SBATCH --ntasks=1");
        let _ = writeln!(s, "#SBATCH --cpus-per-task=1");
        s.push_str(&self.shared_directives());
        let _ = writeln!(s, "#SBATCH --requeue");
        let _ = writeln!(s, "#SBATCH --output={}/merge-%j.out", logs.display());
        let _ = writeln!(s, "set -euo pipefail");
        let _ = writeln!(s, "export RAYON_NUM_THREADS=1");
        let _ = writeln!(
            s,
            "exec {} merge --out {} {}/*",
            quote(&self.binary),
            quote(&self.out),
            quote(&self.out.join("slices"))
        );
        s
    }

    /// `out/slurm/slices-<number>.sbatch`.
    pub fn script_path(&self, number: usize) -> PathBuf {
        self.out.join("slurm").join(format!("slices-{number}.sbatch"))
    }

    /// `out/slurm/merge.sbatch`.
    pub fn merge_path(&self) -> PathBuf {
        self.out.join("slurm").join("merge.sbatch")
    }
}

/// The scripts [`write_scripts`] wrote.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SlurmScripts {
    /// One per job array, with the array's slices.
    pub arrays: Vec<(PathBuf, ArrayPart)>,
    /// The merge job's.
    pub merge: PathBuf,
}

/// Writes the scripts into `options.out/slurm/` (atomically, executable) and creates the directories the
/// jobs write into (`slurm/logs/`, which SLURM does not create, and `slices/`).
pub fn write_scripts(options: &SlurmOptions) -> Result<SlurmScripts> {
    options.check()?;
    let parts = array_parts(options.tasks, options.max_array_size)?;
    for dir in [options.out.join("slurm").join("logs"), options.out.join("slices")] {
        std::fs::create_dir_all(&dir).map_err(|e| Error::io(&dir, e))?;
    }
    let mut arrays = Vec::new();
    for (i, part) in parts.iter().enumerate() {
        let path = options.script_path(i + 1);
        write_script(&path, &options.slice_script(*part, i + 1, parts.len()))?;
        arrays.push((path, *part));
    }
    let merge = options.merge_path();
    write_script(&merge, &options.merge_script())?;
    Ok(SlurmScripts { arrays, merge })
}

fn write_script(path: &Path, text: &str) -> Result<()> {
    write_atomic(path, text.as_bytes())?;
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o755))
            .map_err(|e| Error::io(path, e))?;
    }
    Ok(())
}

/// The job ids of a submitted grid.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Submitted {
    /// One per job array, in order.
    pub arrays: Vec<String>,
    /// The merge job's.
    pub merge: String,
}

/// Submits the scripts with `sbatch --parsable`: every array, then the merge job with
/// `--dependency=afterok:<every array's id>`.
pub fn submit(scripts: &SlurmScripts) -> Result<Submitted> {
    let mut arrays = Vec::new();
    for (path, _) in &scripts.arrays {
        arrays.push(sbatch(&[], path)?);
    }
    let dependency = format!("--dependency=afterok:{}", arrays.join(":"));
    let merge = sbatch(&[&dependency], &scripts.merge)?;
    Ok(Submitted { arrays, merge })
}

/// `sbatch --parsable ARGS SCRIPT`, returning the job id (`--parsable` prints `id` or `id;cluster`).
fn sbatch(args: &[&str], script: &Path) -> Result<String> {
    let output = Command::new("sbatch")
        .arg("--parsable")
        .args(args)
        .arg(script)
        .output()
        .map_err(|e| {
            Error::Invalid(format!(
                "cannot run sbatch ({e}): is this a SLURM login node? The scripts are written; submit {} by hand",
                script.display()
            ))
        })?;
    let stdout = String::from_utf8_lossy(&output.stdout);
    let id = stdout.trim().split(';').next().unwrap_or("").to_string();
    if !output.status.success() || id.is_empty() || !id.chars().all(|c| c.is_ascii_digit()) {
        return Err(Error::Invalid(format!(
            "sbatch {} failed ({}): {}{}",
            script.display(),
            output.status,
            stdout.trim(),
            String::from_utf8_lossy(&output.stderr).trim()
        )));
    }
    Ok(id)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn options(tasks: usize, max_array_size: usize) -> SlurmOptions {
        SlurmOptions {
            preset_name: "paper".into(),
            preset: "/home/ana/robobo-lab/scenarios/grids/paper.ron".into(),
            scenarios: "/home/ana/robobo-lab/scenarios".into(),
            out: "/scratch/ana/paper run".into(),
            binary: "/home/ana/robobo-lab/target/release/robobo-lab".into(),
            runs: 120,
            tasks,
            throttle: Some(8),
            partition: Some("cpu".into()),
            time: Some("2:00:00".into()),
            cpus: 4,
            max_array_size,
            max_array_size_source: "scontrol show config".into(),
        }
    }

    #[test]
    fn arrays_are_split_at_max_array_size() {
        let parts = |tasks, max| {
            array_parts(tasks, max)
                .unwrap()
                .iter()
                .map(|p| (p.offset, p.len))
                .collect::<Vec<_>>()
        };
        assert_eq!(parts(30, 1001), [(0, 30)]);
        assert_eq!(parts(10, 4), [(0, 4), (4, 4), (8, 2)]);
        assert_eq!(parts(8, 4), [(0, 4), (4, 4)]);
        assert!(
            array_parts(3, 0)
                .unwrap_err()
                .to_string()
                .contains("switched off")
        );
    }

    #[test]
    fn max_array_size_is_read_from_scontrol_show_config() {
        // Lines of `scontrol show config` from SLURM 22.05 (the single-node cluster of .ci/slurm-test.sh).
        let config =
            "MaxArraySize            = 4\nMaxBatchRequeue         = 5\nMaxDBDMsgs              = 20000\n";
        assert_eq!(parse_max_array_size(config), Some(4));
        assert_eq!(parse_max_array_size("MaxJobCount = 10000\n"), None);
    }

    #[test]
    fn the_slice_script_runs_its_slice_with_resume_and_the_merge_waits_for_it() {
        let split = options(30, 20);
        let second = split.slice_script(ArrayPart { offset: 20, len: 10 }, 2, 2);
        for line in [
            "#SBATCH --array=0-9%8\n",
            "#SBATCH --cpus-per-task=4\n",
            "#SBATCH --partition=cpu\n",
            "#SBATCH --time=2:00:00\n",
            "#SBATCH --requeue\n",
            "#SBATCH --output=/scratch/ana/paper run/slurm/logs/slice-%A_%a.out\n",
            "OFFSET=20   # slices in the arrays before this one\n",
            "SLICES=30   # slices of the whole grid\n",
            "SLICE=$((OFFSET + SLURM_ARRAY_TASK_ID + 1))\n",
            "exec '/home/ana/robobo-lab/target/release/robobo-lab' grid \\\n",
            "  --out '/scratch/ana/paper run/slices'\"/$SLICE\" \\\n",
            "  --shard \"$SLICE/$SLICES\" \\\n  --resume \\\n  --jobs \"${SLURM_CPUS_PER_TASK:-1}\"\n",
            "#   sbatch '/scratch/ana/paper run/slurm/slices-2.sbatch'\n",
        ] {
            assert!(second.contains(line), "no {line:?} in\n{second}");
        }
        assert!(
            second.starts_with("#!/bin/bash\n# robobo-lab grid \"paper\" on SLURM: slices 21 to 30 of 30")
        );
        let merge = split.merge_script();
        assert!(merge.contains(
            "exec '/home/ana/robobo-lab/target/release/robobo-lab' merge --out '/scratch/ana/paper run' \
             '/scratch/ana/paper run/slices'/*\n"
        ));
        assert!(
            merge.contains("#SBATCH --cpus-per-task=1\n#SBATCH --partition=cpu\n#SBATCH --time=2:00:00\n")
        );
        let unthrottled = SlurmOptions {
            throttle: None,
            partition: None,
            time: None,
            ..options(3, 1001)
        };
        let script = unthrottled.slice_script(ArrayPart { offset: 0, len: 3 }, 1, 1);
        assert!(script.contains("#SBATCH --array=0-2\n"), "{script}");
        assert!(
            !script.contains("--partition") && !script.contains("--time"),
            "{script}"
        );
    }

    #[test]
    fn the_written_scripts_are_valid_bash() {
        let temp = tempfile::tempdir().unwrap();
        let options = SlurmOptions {
            out: temp.path().join("it's here"),
            ..options(9, 4)
        };
        let scripts = write_scripts(&options).unwrap();
        assert_eq!(scripts.arrays.len(), 3);
        assert!(options.out.join("slurm/logs").is_dir() && options.out.join("slices").is_dir());
        for path in scripts.arrays.iter().map(|(p, _)| p).chain([&scripts.merge]) {
            let status = Command::new("bash").arg("-n").arg(path).status().unwrap();
            assert!(status.success(), "{}", std::fs::read_to_string(path).unwrap());
        }
    }

    #[test]
    fn options_slurm_would_refuse_are_refused_first() {
        let error = |o: SlurmOptions| o.check().unwrap_err().to_string();
        assert_eq!(
            error(options(121, 1001)),
            "--tasks 121: the grid \"paper\" has 120 runs, so between 1 and 120 slices"
        );
        assert_eq!(
            error(SlurmOptions {
                time: Some("2 hours".into()),
                ..options(3, 1001)
            }),
            "--time \"2 hours\": a SLURM time is one word"
        );
        assert!(
            error(SlurmOptions {
                cpus: 0,
                ..options(3, 1001)
            })
            .contains("--cpus")
        );
        assert!(
            error(SlurmOptions {
                throttle: Some(0),
                ..options(3, 1001)
            })
            .contains("--throttle")
        );
    }
}
