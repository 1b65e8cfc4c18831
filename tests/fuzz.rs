//! Mutated copies of every shipped scenario file, through the loaders the command line uses: no input
//! may panic or hang; each one is either refused with an error located in the file (`path:line:column`)
//! or valid, and then it is used (a task steps, an agent is built, a machine binds and steps, a preset
//! validates every file it names).
//!
//! The mutations are seeded (ChaCha8), so a failure names a case that reproduces: byte flips (including
//! bytes that are not UTF-8), deletions, duplicated spans, numbers replaced by huge, negative and
//! non-finite ones, and a byte-order mark. `FUZZ_CASES=N cargo test --test tests fuzz` runs N cases per
//! file kind instead of the suite's fixed count.

use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::time::Duration;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use robobo_compose::Scenarios;
use robobo_runner::Preset;

/// Cases per file kind in the suite (overridden by `FUZZ_CASES`).
const SUITE_CASES: usize = 250;
/// The longest one input may take, load and use together; loading alone takes well under a millisecond.
const TIME_BOUND: Duration = Duration::from_secs(10);

fn scenarios_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios")
}

fn cases() -> usize {
    std::env::var("FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(SUITE_CASES)
}

/// Every `.ron` file under `scenarios/<folder>`, recursively, sorted.
fn shipped(folder: &str) -> Vec<PathBuf> {
    fn walk(dir: &Path, out: &mut Vec<PathBuf>) {
        for entry in std::fs::read_dir(dir).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                walk(&path, out);
            } else if path.extension().is_some_and(|e| e == "ron") {
                out.push(path);
            }
        }
    }
    let mut files = Vec::new();
    walk(&scenarios_root().join(folder), &mut files);
    files.sort();
    assert!(!files.is_empty(), "no shipped files under scenarios/{folder}");
    files
}

/// Numbers that break careless arithmetic: the u32 and u64 edges, negatives, and non-finite floats.
const NUMBERS: &[&str] = &[
    "4294967295",
    "4294967296",
    "18446744073709551615",
    "99999999999999999999999",
    "2147483648",
    "65536",
    "1000000000",
    "-1",
    "-4294967295",
    "0",
    "0.0",
    "-0.0",
    "1e308",
    "-1e308",
    "1e-320",
    "NaN",
    "inf",
    "-inf",
];

/// Bytes that matter to RON, and some that are not UTF-8.
const BYTES: &[u8] = b"()[]{},:\"'/-.0123456789eE_xSomeNone \n\t\\\xff\xc3\x80\x00";

/// One mutated copy of `source`: one to three edits.
fn mutate(source: &[u8], rng: &mut ChaCha8Rng) -> Vec<u8> {
    let mut bytes = source.to_vec();
    for _ in 0..rng.random_range(1..=3) {
        if bytes.is_empty() {
            break;
        }
        let at = rng.random_range(0..bytes.len());
        match rng.random_range(0..10) {
            0 | 1 => bytes[at] = BYTES[rng.random_range(0..BYTES.len())],
            2 => bytes[at] = rng.random(),
            3 | 4 => {
                let end = (at + rng.random_range(1..=24)).min(bytes.len());
                bytes.drain(at..end);
            }
            5 => {
                let end = (at + rng.random_range(1..=48)).min(bytes.len());
                let span = bytes[at..end].to_vec();
                let to = rng.random_range(0..=bytes.len());
                bytes.splice(to..to, span);
            }
            6..=8 => replace_a_number(&mut bytes, rng),
            _ => bytes.splice(0..0, [0xEF, 0xBB, 0xBF]).for_each(drop),
        }
    }
    bytes
}

/// Replaces one number of the text (a run of digits, with its sign and decimals) by one of [`NUMBERS`].
fn replace_a_number(bytes: &mut Vec<u8>, rng: &mut ChaCha8Rng) {
    let mut spans = Vec::new();
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i].is_ascii_digit() {
            let start = if i > 0 && bytes[i - 1] == b'-' { i - 1 } else { i };
            while i < bytes.len() && (bytes[i].is_ascii_digit() || bytes[i] == b'.') {
                i += 1;
            }
            spans.push((start, i));
        } else {
            i += 1;
        }
    }
    if spans.is_empty() {
        return;
    }
    let (start, end) = spans[rng.random_range(0..spans.len())];
    let number = NUMBERS[rng.random_range(0..NUMBERS.len())];
    bytes.splice(start..end, number.bytes());
}

/// What happened to one input.
enum Outcome {
    Valid,
    Refused(String),
}

/// Runs every case of one file kind: `use_file(path)` loads the mutated file at `path` as the CLI does
/// and uses it when valid. Fails on a panic, a hang past [`TIME_BOUND`], or an error that does not name
/// `path:line:column`.
fn fuzz(kind: &str, files: &[PathBuf], use_file: fn(&Path) -> Outcome) {
    let scratch = tempfile::tempdir().unwrap();
    let originals: Vec<Vec<u8>> = files.iter().map(|p| std::fs::read(p).unwrap()).collect();
    let mut rng = ChaCha8Rng::seed_from_u64(0x00F0_22ED);
    let (mut valid, mut refused) = (0usize, 0usize);
    for case in 0..cases() {
        let which = case % files.len();
        let mutated = mutate(&originals[which], &mut rng);
        // The file keeps its name (a preset's name is its stem), in a folder of its own.
        let dir = scratch.path().join(format!("case{case}"));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join(files[which].file_name().unwrap());
        std::fs::write(&path, &mutated).unwrap();
        let describe = || {
            format!(
                "{kind} case {case}, a mutation of {} (kept at {}):\n{}",
                files[which].display(),
                path.display(),
                String::from_utf8_lossy(&mutated)
            )
        };
        let (send, receive) = mpsc::channel();
        let input = path.clone();
        let worker = std::thread::spawn(move || {
            let _ = send.send(use_file(&input));
        });
        match receive.recv_timeout(TIME_BOUND) {
            Ok(Outcome::Valid) => valid += 1,
            Ok(Outcome::Refused(message)) => {
                // README: every error names file:line:column, or (an unknown name) lists the valid names.
                assert!(
                    is_located(&message, &path) || message.contains("(known: "),
                    "{}\nrefused without a file:line:column position: {message}",
                    describe()
                );
                refused += 1;
            }
            Err(mpsc::RecvTimeoutError::Timeout) => {
                // Keep the case on disk for a look; the stuck thread ends with the test process.
                std::mem::forget(scratch);
                panic!("{}\ntook longer than {TIME_BOUND:?}", describe());
            }
            Err(mpsc::RecvTimeoutError::Disconnected) => {
                std::mem::forget(scratch);
                panic!("{}\npanicked (message above)", describe());
            }
        }
        worker.join().unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
    }
    // Both outcomes must occur, or the mutations are too tame (or too wild) to test anything.
    assert!(
        valid > 0 && refused > cases() / 4,
        "{kind}: {valid} valid and {refused} refused of {}",
        cases()
    );
}

/// Whether `message` names `path` followed by `:line:column` with both numbers at least 1.
fn is_located(message: &str, path: &Path) -> bool {
    let name = path.display().to_string();
    message.match_indices(&name).any(|(at, _)| {
        let mut parts = message[at + name.len()..].splitn(4, ':');
        let empty = parts.next() == Some("");
        let number = |p: Option<&str>| p.and_then(|s| s.parse::<usize>().ok()).is_some_and(|n| n >= 1);
        empty && number(parts.next()) && number(parts.next())
    })
}

fn use_task(path: &Path) -> Outcome {
    if path.file_name().is_some_and(|n| n == "grasp.ron") {
        return match robobo_sim::GraspTask::from_path(path) {
            Err(e) => Outcome::Refused(e.to_string()),
            Ok(task) => {
                let mut env = robobo_sim::GraspEnv::new(&task);
                let mut rng = ChaCha8Rng::seed_from_u64(1);
                env.reset(1);
                for _ in 0..3 {
                    if env.step(rng.random_range(0..task.num_actions())).is_err() {
                        break;
                    }
                }
                Outcome::Valid
            }
        };
    }
    let task = match robobo_sim::Task::from_path(path) {
        Err(e) => return Outcome::Refused(e.to_string()),
        Ok(task) => task,
    };
    // The step `render --task FILE` takes next: build the world and play a few steps.
    let mut env = robobo_sim::Env::new(&task).expect("a task that loads builds an environment");
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    for seed in 0..2 {
        env.reset(seed);
        for _ in 0..20 {
            let step = env.step(rng.random_range(0..task.actions.len())).unwrap();
            assert!(env.observation().iter().all(|v| v.is_finite()));
            if step.terminated || step.truncated {
                break;
            }
        }
    }
    Outcome::Valid
}

fn use_agent(path: &Path) -> Outcome {
    let config = match agent::DqnConfig::from_path(path) {
        Err(e) => return Outcome::Refused(e.to_string()),
        Ok(config) => config,
    };
    // What `grid`/`train` do next: validate a grid of one cell naming this file (for convolutions or an
    // LSTM on seed 001's pixel task, else on collect's features), then build the agent.
    let pixels = !(config.conv_layers.is_empty() && config.lstm.is_none());
    let (task, machine) = if pixels {
        ("touch_any_pixels", "seed001/touch_any")
    } else {
        ("collect", "observation")
    };
    let preset = path.with_file_name("one_cell.ron");
    std::fs::write(
        &preset,
        format!(
            "(tasks: [{task:?}], rewards: [(machine: {machine:?})], seeds: 1, agent: {:?}, \
             episodes: {{{task:?}: 1}}, eval_episodes: 1)",
            path.display().to_string()
        ),
    )
    .unwrap();
    let scenarios = Scenarios::new(scenarios_root());
    if let Err(e) = robobo_runner::validate(Preset::load(&preset).unwrap(), &scenarios) {
        return Outcome::Refused(e.to_string());
    }
    let root = scenarios_root();
    let task = robobo_sim::Task::from_path(root.join(format!("tasks/{task}.ron"))).unwrap();
    let machine = reward_fsm::Machine::from_path(root.join(format!("rewards/{machine}.ron"))).unwrap();
    let env = robobo_compose::ShapedTask::new(&task, &machine, config.gamma, false).unwrap();
    let mut dqn =
        robobo_runner::new_agent(&env, &config, 0, "fuzz").expect("an agent that passed validation builds");
    let observation = vec![0.5f32; dqn.observation_len()];
    dqn.act_greedy(&observation).unwrap();
    Outcome::Valid
}

fn use_machine(path: &Path) -> Outcome {
    let machine = match reward_fsm::Machine::from_path(path) {
        Err(e) => return Outcome::Refused(e.to_string()),
        Ok(machine) => machine,
    };
    // Bind it to every signal it declares, in declaration order, and step it on random values.
    let names: Vec<String> = machine.signal_names().map(str::to_owned).collect();
    let mut bound = match machine.bind(&names, 0.99) {
        Err(e) => return Outcome::Refused(e.to_string()),
        Ok(bound) => bound,
    };
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut values = vec![0.0f64; names.len()];
    let mut fill = |values: &mut Vec<f64>| {
        for v in values.iter_mut() {
            *v = f64::from(rng.random_range(0u8..=3)) * rng.random_range(-2.0..2.0);
        }
    };
    fill(&mut values);
    if bound.reset_with(&values).is_err() {
        return Outcome::Valid;
    }
    for _ in 0..50 {
        fill(&mut values);
        match bound.step(&values) {
            Ok(outcome) if outcome.terminated() || outcome.truncated() => {
                fill(&mut values);
                let _ = bound.reset_with(&values);
            }
            Ok(_) | Err(_) => {}
        }
    }
    Outcome::Valid
}

fn use_preset(path: &Path) -> Outcome {
    let scenarios = Scenarios::new(scenarios_root());
    let preset = match Preset::load(path) {
        Err(e) => return Outcome::Refused(e.to_string()),
        Ok(preset) => preset,
    };
    match robobo_runner::validate(preset, &scenarios) {
        Err(e) => Outcome::Refused(e.to_string()),
        Ok(grid) => {
            let runs = robobo_runner::runs_of(&grid.preset);
            assert!(!runs.is_empty());
            Outcome::Valid
        }
    }
}

#[test]
fn mutated_task_files_are_refused_with_a_position_or_run() {
    fuzz("task", &shipped("tasks"), use_task);
}

#[test]
fn mutated_agent_files_are_refused_with_a_position_or_build_an_agent() {
    fuzz("agent", &shipped("agents"), use_agent);
}

#[test]
fn mutated_reward_machines_are_refused_with_a_position_or_step() {
    fuzz("machine", &shipped("rewards"), use_machine);
}

#[test]
fn mutated_grid_presets_are_refused_with_a_position_or_validate() {
    fuzz("preset", &shipped("grids"), use_preset);
}

#[test]
fn a_task_whose_counts_overflow_u32_is_refused_at_once() {
    // The file that hung `render`: obstacles.count + food.count wrapped around u32 to 2.
    let text = std::fs::read_to_string(scenarios_root().join("tasks/collect.ron"))
        .unwrap()
        .replace(
            "obstacles: None,",
            "obstacles: Some((count: 4294967295, min_size: 0.1, max_size: 0.17, height: 0.15, \
             clear_radius: 0.35)),",
        )
        .replace("food: Some((count: 7,", "food: Some((count: 3,");
    assert!(text.contains("4294967295"));
    let started = std::time::Instant::now();
    let error = robobo_sim::Task::from_ron_str(&text, "overflow.ron").unwrap_err();
    assert!(started.elapsed() < Duration::from_secs(1));
    // Located at the food's `count` key.
    let (line, food) = text
        .lines()
        .enumerate()
        .find(|(_, l)| l.contains("food: Some((count: 3,"))
        .unwrap();
    let column = food.find("count").unwrap() + 1;
    assert_eq!(
        error.to_string(),
        format!(
            "overflow.ron:{}:{column}: field `food.count`: 4294967298 obstacles and food do not fit: the \
             arena has 46 free placement cells (0.25 m each, a few kept free for the block and target)",
            line + 1
        )
    );
}

/// Cases a long fuzz run (2,500 cases per kind) found: a convolution of 2^64 - 1 channels (the network's
/// size computation must not overflow), a scale of 1e308 (a task's observation must stay finite), and a
/// grasp jitter of 1e308 (its random draw must not panic). Each is refused at its value, against a
/// documented bound.
#[test]
fn the_cases_the_long_fuzz_run_found_are_refused_at_their_values() {
    let dir = tempfile::tempdir().unwrap();
    let agent = std::fs::read_to_string(scenarios_root().join("agents/seed001/cnn_lstm.ron"))
        .unwrap()
        .replacen(
            "(channels: 32, kernel: 5, stride: 2)",
            "(channels: 18446744073709551615, kernel: 5, stride: 2)",
            1,
        );
    let path = dir.path().join("cnn_lstm.ron");
    std::fs::write(&path, &agent).unwrap();
    let Outcome::Refused(message) = use_agent(&path) else {
        panic!("the agent was accepted");
    };
    assert!(is_located(&message, &path), "{message}");
    assert!(
        message.ends_with("field `conv_layers[1].channels`: must be at most 4096, got 18446744073709551615"),
        "{message}"
    );

    let task = std::fs::read_to_string(scenarios_root().join("tasks/collect.ron"))
        .unwrap()
        .replacen("Wheels(Linear(0.01))", "Wheels(Linear(1e308))", 1);
    assert!(task.contains("1e308"));
    let path = dir.path().join("collect.ron");
    std::fs::write(&path, &task).unwrap();
    let Outcome::Refused(message) = use_task(&path) else {
        panic!("the task was accepted");
    };
    assert!(is_located(&message, &path), "{message}");
    assert!(
        message.ends_with("part 1: the normalisation scale must be positive and at most 1000000 (got 1e308)"),
        "{message}"
    );

    // A jitter of 1e308 made the grasp model's uniform draw over [-jitter, jitter] panic (its width
    // overflows).
    let grasp = std::fs::read_to_string(scenarios_root().join("tasks/grasp.ron"))
        .unwrap()
        .replacen("jitter: 0.05", "jitter: 1e308", 1);
    let path = dir.path().join("grasp.ron");
    std::fs::write(&path, &grasp).unwrap();
    let Outcome::Refused(message) = use_task(&path) else {
        panic!("the grasp task was accepted");
    };
    assert!(is_located(&message, &path), "{message}");
    assert!(
        message.ends_with("field `jitter`: must be at most 1000000 (got 1e308)"),
        "{message}"
    );
}
