//! `robobo-lab grid` end to end: the real binary on a tiny grid, every output file checked, and an
//! interrupted grid resumed to the same results as an uninterrupted one.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

pub(crate) fn lab() -> Command {
    let mut command = Command::new(env!("CARGO_BIN_EXE_robobo-lab"));
    command.current_dir(repo());
    command
}

/// Runs `command`, failing the test with its standard error unless it succeeds.
pub(crate) fn succeed(command: &mut Command) -> std::process::Output {
    let output = command.output().unwrap();
    assert!(
        output.status.success(),
        "{command:?} failed: {}",
        String::from_utf8_lossy(&output.stderr)
    );
    output
}

/// The frames of the GIF at `path`.
fn gif_frames(path: &Path) -> Vec<image::Frame> {
    let file = std::io::BufReader::new(std::fs::File::open(path).unwrap());
    let decoder = image::codecs::gif::GifDecoder::new(file).unwrap();
    image::AnimationDecoder::into_frames(decoder)
        .collect_frames()
        .unwrap()
}

/// Writes a preset into `dir` and returns its path.
pub(crate) fn preset(dir: &Path, name: &str, text: &str) -> PathBuf {
    let path = dir.join(format!("{name}.ron"));
    std::fs::write(&path, text).unwrap();
    path
}

const TINY: &str = r#"(
    tasks: ["avoid", "collect", "push_home"],
    rewards: [(machine: "ground_truth"), (machine: "observation"), (machine: "state_machine"),
              (machine: "state_machine", phase_observation: true)],
    seeds: 1,
    agent: "quick",
    episodes: {"avoid": 2, "collect": 2, "push_home": 2},
    eval_episodes: 1,
)"#;

fn run_ids(out: &Path) -> Vec<String> {
    let mut ids: Vec<String> = std::fs::read_dir(out.join("runs"))
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    ids.sort();
    ids
}

#[test]
fn a_tiny_grid_writes_every_output_file() {
    let temp = tempfile::tempdir().unwrap();
    let out = temp.path().join("out");
    let preset = preset(temp.path(), "tiny", TINY);
    let output = lab()
        .args(["grid", "--jobs", "2", "--preset"])
        .arg(&preset)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(output.status.success(), "grid failed: {stderr}");
    assert_eq!(
        stderr.matches("done  ").count(),
        12,
        "one line per finished run: {stderr}"
    );

    let ids = run_ids(&out);
    assert_eq!(ids.len(), 12);
    assert!(
        ids.contains(&"push_home__state_machine_with_phase__s0".to_string()),
        "{ids:?}"
    );
    for id in &ids {
        let dir = out.join("runs").join(id);
        for file in [
            "config.ron",
            "episodes.csv",
            "result.json",
            "checkpoint/weights.safetensors",
        ] {
            assert!(dir.join(file).is_file(), "{id}: missing {file}");
        }
        let mut csv = csv::Reader::from_path(dir.join("episodes.csv")).unwrap();
        let header: Vec<String> = csv.headers().unwrap().iter().map(str::to_string).collect();
        for column in [
            "episode",
            "task_metric",
            "collisions",
            "food_collected",
            "delivered",
            "shaped_return",
            "epsilon",
            "mean_loss",
            "max_q",
            "max_q_target",
            "td_target",
            "wall_ms",
        ] {
            assert!(
                header.iter().any(|h| h == column),
                "{id}: no column {column} in {header:?}"
            );
        }
        assert!(
            header.iter().any(|h| h.starts_with("term_")),
            "{id}: no term columns"
        );
        assert!(
            header.iter().any(|h| h.starts_with("phase_steps_")),
            "{id}: no phase columns"
        );
        let rows: Vec<csv::StringRecord> = csv.records().map(Result::unwrap).collect();
        assert_eq!(rows.len(), 2, "{id}: one row per training episode");
        // Every episode spends each of its steps in exactly one phase.
        for row in &rows {
            let steps: u64 = row[header.iter().position(|h| h == "steps").unwrap()]
                .parse()
                .unwrap();
            let in_phases: u64 = header
                .iter()
                .zip(row.iter())
                .filter(|(h, _)| h.starts_with("phase_steps_"))
                .map(|(_, v)| v.parse::<u64>().unwrap())
                .sum();
            assert_eq!(in_phases, steps, "{id}");
            // The machine's exact return is its terms' sums plus bonuses, terminal reward and shaping;
            // the agent's `shaped_return` is the same rewards summed as f32.
            let cell = |name: &str| -> f64 {
                row[header.iter().position(|h| h == name).unwrap()]
                    .parse()
                    .unwrap()
            };
            let parts: f64 = header
                .iter()
                .zip(row.iter())
                .filter(|(h, _)| h.starts_with("term_"))
                .map(|(_, v)| v.parse::<f64>().unwrap())
                .sum::<f64>()
                + cell("bonus")
                + cell("terminal_reward")
                + cell("shaping");
            // The Q-scale over the probe set is measured after every episode, from the first.
            assert!(
                cell("max_q").is_finite() && cell("max_q_target").is_finite(),
                "{id}: {row:?}"
            );
            let exact = cell("machine_return");
            assert!(
                (parts - exact).abs() <= 1e-9 * exact.abs().max(1.0),
                "{id}: parts {parts} != machine_return {exact}"
            );
            assert!(
                (cell("shaped_return") - exact).abs() <= 1e-4 * exact.abs().max(1.0) * steps as f64,
                "{id}: shaped_return {} far from machine_return {exact}",
                cell("shaped_return")
            );
        }
        let result: serde_json::Value =
            serde_json::from_slice(&std::fs::read(dir.join("result.json")).unwrap()).unwrap();
        assert_eq!(result["training_metric"].as_array().unwrap().len(), 2);
        assert_eq!(result["max_q"].as_array().unwrap().len(), 2);
        assert!(result["final_metric"].as_f64().unwrap().is_finite());
    }

    for png in [
        "plots/learning_curve_avoid.png",
        "plots/learning_curve_collect.png",
        "plots/learning_curve_push_home.png",
        "plots/overview.png",
    ] {
        let image = image::open(out.join(png)).unwrap_or_else(|e| panic!("{png}: {e}"));
        assert!(
            image.width() >= 400 && image.height() >= 300,
            "{png} is {}x{}",
            image.width(),
            image.height()
        );
    }
    let gifs: Vec<PathBuf> = std::fs::read_dir(out.join("gifs"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    assert_eq!(gifs.len(), 12, "a GIF per cell: {gifs:?}");
    for gif in &gifs {
        let frames = gif_frames(gif);
        assert!(frames.len() >= 2, "{}: {} frames", gif.display(), frames.len());
    }

    let summary = std::fs::read_to_string(out.join("summary.csv")).unwrap();
    assert_eq!(
        summary.lines().count(),
        1 + 12,
        "a header and a row per cell:\n{summary}"
    );
    assert!(
        std::fs::read_to_string(out.join("summary.md"))
            .unwrap()
            .contains("push_home")
    );

    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    let mut references = 0;
    for attribute in ["src=\"", "href=\""] {
        for piece in html.split(attribute).skip(1) {
            let target = &piece[..piece.find('"').unwrap()];
            if target.starts_with('#') {
                continue;
            }
            assert!(
                !target.contains("://"),
                "report.html loads {target} from elsewhere"
            );
            assert!(
                out.join(target).is_file(),
                "report.html references {target}, which does not exist"
            );
            references += 1;
        }
    }
    assert!(
        references >= 4 + 12,
        "report.html shows the plots and the GIFs ({references} references)"
    );
    // One checkpoint: `eval` plays it greedily, `render` films it in the task it was trained on.
    let run = out.join("runs").join("push_home__state_machine__s0");
    let eval = lab()
        .args(["eval", "--episodes", "3"])
        .arg(&run)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&eval.stdout);
    assert!(eval.status.success(), "{}", String::from_utf8_lossy(&eval.stderr));
    assert_eq!(stdout.matches("  seed ").count(), 3, "{stdout}");
    assert!(stdout.contains("mean delivered "), "{stdout}");
    let gif = temp.path().join("trained.gif");
    succeed(
        lab()
            .args(["render", "--size", "96", "--policy"])
            .arg(&run)
            .arg("--out")
            .arg(&gif),
    );
    let frames = gif_frames(&gif);
    assert!(frames.len() >= 2 && frames[0].buffer().width() == 96);
    let wrong = lab()
        .args(["render", "--task", "avoid", "--policy"])
        .arg(&run)
        .arg("--out")
        .arg(&gif)
        .output()
        .unwrap();
    assert_eq!(wrong.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&wrong.stderr).contains("was trained on task \"push_home\""));
}

/// Everything of a run's results that does not depend on the machine's speed: `result.json` without
/// its wall time and time breakdown, and `episodes.csv` without its wall-time column, for every run under `out/runs/`.
/// A run whose files cannot be read or lack those fields fails the test, naming the run: comparing
/// results must never drop a run silently.
fn results_without_wall_time(out: &Path) -> Vec<(String, String, String)> {
    run_ids(out)
        .into_iter()
        .map(|id| {
            let dir = out.join("runs").join(&id);
            let read = |file: &str| {
                std::fs::read_to_string(dir.join(file))
                    .unwrap_or_else(|e| panic!("{id}: cannot read {file}: {e}"))
            };
            let mut result: serde_json::Value = serde_json::from_str(&read("result.json"))
                .unwrap_or_else(|e| panic!("{id}: result.json is not JSON: {e}"));
            for timing in ["wall_s", "time"] {
                let removed = result.as_object_mut().and_then(|r| r.remove(timing));
                assert!(removed.is_some(), "{id}: result.json has no {timing}: {result}");
            }
            let csv = read("episodes.csv");
            let wall = csv
                .lines()
                .next()
                .and_then(|header| header.split(',').position(|h| h == "wall_ms"))
                .unwrap_or_else(|| panic!("{id}: episodes.csv has no wall_ms column"));
            let csv = csv
                .lines()
                .map(|line| {
                    line.split(',')
                        .enumerate()
                        .filter(|(i, _)| *i != wall)
                        .map(|(_, c)| c)
                        .collect::<Vec<_>>()
                        .join(",")
                })
                .collect::<Vec<_>>()
                .join("\n");
            (id, result.to_string(), csv)
        })
        .collect()
}

const RESUMABLE: &str = r#"(
    tasks: ["avoid", "collect"],
    rewards: [(machine: "ground_truth"), (machine: "observation")],
    seeds: 2,
    agent: "quick",
    episodes: {"avoid": 4, "collect": 4},
    eval_episodes: 1,
    gifs: false,
)"#;

#[test]
fn a_killed_grid_resumes_without_redoing_finished_runs_and_ends_as_an_uninterrupted_one() {
    let temp = tempfile::tempdir().unwrap();
    let preset = preset(temp.path(), "resumable", RESUMABLE);
    let interrupted = temp.path().join("interrupted");
    let whole = temp.path().join("whole");

    // One job, so runs finish one by one; kill -9 as soon as the first has finished.
    let mut child = lab()
        .args(["grid", "--jobs", "1", "--preset"])
        .arg(&preset)
        .arg("--out")
        .arg(&interrupted)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let deadline = Instant::now() + Duration::from_secs(120);
    let finished = |out: &Path| -> Vec<String> {
        std::fs::read_dir(out.join("runs"))
            .map(|d| {
                d.flatten()
                    .filter(|e| e.path().join("result.json").is_file())
                    .map(|e| e.file_name().into_string().unwrap())
                    .collect()
            })
            .unwrap_or_default()
    };
    while finished(&interrupted).is_empty() {
        assert!(Instant::now() < deadline, "no run finished within two minutes");
        assert!(
            child.try_wait().unwrap().is_none(),
            "the grid ended before it could be interrupted"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    child.kill().unwrap(); // SIGKILL on Unix: no clean-up runs
    child.wait().unwrap();
    let before = finished(&interrupted);
    assert!(
        before.len() < 8,
        "the grid was interrupted before its end ({} runs finished)",
        before.len()
    );
    let mtimes: Vec<_> = before
        .iter()
        .map(|id| {
            std::fs::metadata(interrupted.join("runs").join(id).join("result.json"))
                .unwrap()
                .modified()
                .unwrap()
        })
        .collect();

    // Without --resume the directory is refused, naming the way out.
    let refused = lab()
        .args(["grid", "--preset"])
        .arg(&preset)
        .arg("--out")
        .arg(&interrupted)
        .output()
        .unwrap();
    assert!(!refused.status.success());
    assert!(String::from_utf8_lossy(&refused.stderr).contains("--resume"));

    let resumed = lab()
        .args(["grid", "--resume", "--jobs", "2", "--preset"])
        .arg(&preset)
        .arg("--out")
        .arg(&interrupted)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&resumed.stderr);
    assert!(resumed.status.success(), "{stderr}");
    assert_eq!(stderr.matches("kept  ").count(), before.len(), "{stderr}");
    assert_eq!(stderr.matches("done  ").count(), 8 - before.len(), "{stderr}");
    for (id, mtime) in before.iter().zip(mtimes) {
        let now = std::fs::metadata(interrupted.join("runs").join(id).join("result.json"))
            .unwrap()
            .modified()
            .unwrap();
        assert_eq!(now, mtime, "{id} was redone");
    }

    succeed(
        lab()
            .args(["grid", "--jobs", "2", "--preset"])
            .arg(&preset)
            .arg("--out")
            .arg(&whole),
    );
    let (a, b) = (
        results_without_wall_time(&interrupted),
        results_without_wall_time(&whole),
    );
    assert_eq!(a.len(), 8);
    assert_eq!(
        a, b,
        "a resumed grid must give the uninterrupted grid's results, on any number of jobs"
    );
}

#[test]
fn resume_refuses_a_run_written_by_another_configuration() {
    let temp = tempfile::tempdir().unwrap();
    let one = r#"(
    tasks: ["avoid"],
    rewards: [(machine: "ground_truth")],
    seeds: 1,
    agent: "quick",
    episodes: {"avoid": 2},
    eval_episodes: 1,
    gifs: false,
)"#;
    let out = temp.path().join("out");
    let grid = |preset: &Path| {
        lab()
            .args(["grid", "--resume", "--preset"])
            .arg(preset)
            .arg("--out")
            .arg(&out)
            .output()
            .unwrap()
    };
    let same = preset(temp.path(), "one", one);
    let first = grid(&same);
    assert!(
        first.status.success(),
        "{}",
        String::from_utf8_lossy(&first.stderr)
    );
    let config = out.join("runs/avoid__ground_truth__s0/config.ron");
    let written = std::fs::read_to_string(&config).unwrap();
    assert!(written.contains("episodes: 2"), "{written}");
    // The same configuration resumes: the finished run is kept.
    let again = grid(&same);
    assert!(again.status.success());
    assert_eq!(
        String::from_utf8_lossy(&again.stderr).matches("kept  ").count(),
        1
    );
    let refused = |output: std::process::Output, why: &str| {
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert_eq!(output.status.code(), Some(1), "{why}: {stderr}");
        assert!(
            stderr.contains(&format!(
                "{} was written by a different configuration",
                config.display()
            )),
            "{why}: {stderr}"
        );
    };
    // Another episode count is another configuration.
    let longer = preset(
        temp.path(),
        "longer",
        &one.replace(r#""avoid": 2"#, r#""avoid": 3"#),
    );
    // The slice's manifest (`slice.json`) refuses another preset first ...
    let by_manifest = grid(&longer);
    let stderr = String::from_utf8_lossy(&by_manifest.stderr);
    assert_eq!(by_manifest.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("slice.json belongs to another grid or code version"),
        "{stderr}"
    );
    // ... and without a manifest (a grid written before manifests existed) each run's config.ron does.
    std::fs::remove_file(out.join("slice.json")).unwrap();
    refused(grid(&longer), "changed preset");
    // A refused resume writes no manifest of its own (it would claim the slice for the new preset).
    assert!(
        !out.join("slice.json").exists(),
        "a refused resume wrote slice.json"
    );
    // An emptied config.ron is not this run's configuration either.
    std::fs::write(&config, "").unwrap();
    refused(grid(&same), "empty config.ron");
}

#[test]
fn bad_input_is_refused_before_training_with_the_valid_choices() {
    let temp = tempfile::tempdir().unwrap();
    let out = temp.path().join("never");
    let bad_signal = temp.path().join("needs_battery.ron");
    std::fs::write(
        &bad_signal,
        r#"Machine(signals: {"battery_level": Number}, initial: "a",
            phases: [Phase(name: "a", terms: [Term(name: "t", weight: 1.0, expr: "battery_level")])])"#,
    )
    .unwrap();
    let bad_preset = preset(
        temp.path(),
        "bad",
        &TINY.replace(r#""push_home": 2"#, r#""push_hom": 2"#),
    );
    let cases: Vec<(Vec<String>, &str)> = vec![
        (
            vec!["grid".into(), "--preset".into(), "quik".into()],
            "unknown preset \"quik\" (known: deploy, deploy-smoke, paper, quick, smoke)",
        ),
        (
            vec![
                "train".into(),
                "--task".into(),
                "colect".into(),
                "--reward".into(),
                "observation".into(),
            ],
            // Every task file is listed, the paper's three among them.
            "unknown task \"colect\" (known: avoid, collect, ",
        ),
        (
            vec![
                "train".into(),
                "--task".into(),
                "collect".into(),
                "--reward".into(),
                "ground_truht".into(),
            ],
            "unknown reward \"ground_truht\" (known: ground_truth, observation, state_machine)",
        ),
        (
            vec![
                "train".into(),
                "--task".into(),
                "avoid".into(),
                "--reward".into(),
                bad_signal.display().to_string(),
            ],
            "battery_level",
        ),
        (
            vec!["grid".into(), "--preset".into(), bad_preset.display().to_string()],
            "gives no episode count for task \"push_home\"",
        ),
        (
            vec![
                "grid".into(),
                "--preset".into(),
                temp.path().join("absent.ron").display().to_string(),
            ],
            "absent.ron",
        ),
    ];
    for (args, expected) in cases {
        let output = lab().args(&args).arg("--out").arg(&out).output().unwrap();
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert_eq!(output.status.code(), Some(1), "{args:?}: {stderr}");
        assert!(
            stderr.starts_with("error: ") && stderr.contains(expected),
            "{args:?}: expected {expected:?} in {stderr}"
        );
        assert!(
            !out.exists(),
            "{args:?}: nothing may be written before the inputs are valid"
        );
    }
}

#[test]
fn shards_run_apart_and_merged_give_the_whole_grid() {
    let temp = tempfile::tempdir().unwrap();
    let preset = preset(temp.path(), "resumable", RESUMABLE);
    let run = |out: &Path, extra: &[&str]| {
        succeed(
            lab()
                .args(["grid", "--jobs", "2", "--preset"])
                .arg(&preset)
                .arg("--out")
                .arg(out)
                .args(extra),
        );
    };
    let (whole, first, second, merged) = (
        temp.path().join("whole"),
        temp.path().join("first"),
        temp.path().join("second"),
        temp.path().join("merged"),
    );
    run(&whole, &[]);
    run(&first, &["--shard", "1/2"]);
    run(&second, &["--shard", "2/2"]);
    assert_eq!(run_ids(&first).len() + run_ids(&second).len(), 8);
    assert!(
        run_ids(&first).iter().all(|id| !run_ids(&second).contains(id)),
        "the slices are disjoint"
    );

    let output = succeed(
        lab()
            .arg("merge")
            .arg("--out")
            .arg(&merged)
            .arg(&first)
            .arg(&second),
    );
    assert!(String::from_utf8_lossy(&output.stdout).contains("merged 8 runs"));
    let whole_results = results_without_wall_time(&whole);
    assert_eq!(whole_results.len(), 8, "every run of the whole grid is compared");
    assert_eq!(results_without_wall_time(&merged), whole_results);
    // The report of the merged grid is the report of the whole grid: same statistics, same winners.
    assert_eq!(
        std::fs::read_to_string(merged.join("summary.csv")).unwrap(),
        std::fs::read_to_string(whole.join("summary.csv")).unwrap()
    );
}

/// A small convolutional agent for the pixel tasks: learning starts after 30 steps, so a few short
/// episodes make real gradient steps through the convolutions.
const TINY_CNN: &str = r#"(
    conv_layers: [(channels: 4, kernel: 8, stride: 4), (channels: 8, kernel: 3, stride: 2)],
    hidden_sizes: [16],
    learning_rate: 0.001,
    batch_size: 8,
    buffer_size: 300,
    learning_starts: 30,
    train_frequency: 2,
    target_update: Hard(every_steps: 50),
    epsilon: (exploration_episodes: 1, decay: Linear(steps: 200)),
)"#;

#[test]
fn a_pixel_cnn_trains_from_the_cli_reproducibly_and_its_checkpoint_evaluates() {
    let temp = tempfile::tempdir().unwrap();
    let agent = preset(temp.path(), "tiny_cnn", TINY_CNN);
    let out = temp.path().join("px");
    let train = |out: &Path| {
        succeed(
            lab()
                .args([
                    "train",
                    "--task",
                    "touch_any_pixels",
                    "--reward",
                    "seed001/touch_any",
                ])
                .arg("--agent")
                .arg(&agent)
                .args(["--episodes", "4", "--eval-episodes", "3", "--seed", "2"])
                .arg("--out")
                .arg(out),
        )
    };
    train(&out);
    let run = out.join("runs").join("touch_any_pixels__touch_any__s2");
    let result: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("result.json")).unwrap()).unwrap();
    assert_eq!(result["episodes"], 4);
    let total_steps = result["total_steps"].as_u64().unwrap();
    assert!(total_steps > 40, "{total_steps} steps: past learning_starts");
    // The checkpoint holds the convolutions and the image shape it was trained on.
    let meta = std::fs::read_to_string(run.join("checkpoint/agent.ron")).unwrap();
    assert!(meta.contains("image: Some((4, 64, 64))"), "{meta}");
    // `eval` plays the checkpoint greedily on held-out worlds, the same numbers every time.
    let eval = || {
        let output = succeed(lab().args(["eval", "--episodes", "3"]).arg(&run));
        String::from_utf8_lossy(&output.stdout).into_owned()
    };
    let first = eval();
    assert_eq!(first.matches("  seed ").count(), 3, "{first}");
    assert!(first.contains("mean success "), "{first}");
    assert_eq!(eval(), first);
    // The same seed trains to the same numbers.
    let again = temp.path().join("px_again");
    train(&again);
    let first_results = results_without_wall_time(&out);
    assert_eq!(first_results.len(), 1, "the one run is compared");
    assert_eq!(results_without_wall_time(&again), first_results);
    // Convolutions on a task whose observation is not only frames are refused before training.
    let wrong = lab()
        .args(["train", "--task", "touch_any", "--reward", "seed001/touch_any"])
        .arg("--agent")
        .arg(&agent)
        .arg("--out")
        .arg(temp.path().join("never"))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&wrong.stderr);
    assert_eq!(wrong.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains(&format!(
            "{}:2:18: agent config field `conv_layers`: convolutions and an LSTM need a task whose \
             observation is camera frames only",
            agent.display()
        )),
        "{stderr}"
    );
    assert!(!temp.path().join("never").exists());
}
