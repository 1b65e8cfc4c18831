//! robobo-sim's integration tests: the "Must show" list with real values.

use std::path::PathBuf;

use robobo_sim::{Env, SIGNAL_NAMES, Task, check_env, signal_index};

fn tasks_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/tasks")
}

fn load(name: &str) -> Task {
    Task::from_path(tasks_dir().join(format!("{name}.ron"))).unwrap()
}

fn sig(env: &Env, name: &str) -> f64 {
    env.signals()[signal_index(name).unwrap_or_else(|| panic!("no signal {name}"))]
}

#[test]
fn every_task_file_passes_check_env() {
    let mut files: Vec<_> = std::fs::read_dir(tasks_dir())
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    files.sort();
    assert!(files.len() >= 3);
    for path in files {
        let task = Task::from_path(&path).unwrap();
        let report = check_env(&task, 11, 700).unwrap_or_else(|e| panic!("{e}"));
        assert!(
            report.episodes >= 1,
            "{}: no episode finished in 700 steps",
            path.display()
        );
    }
}

#[test]
fn smoke_print() {
    for name in ["avoid", "collect", "push_home"] {
        let task = load(name);
        let mut env = Env::new(&task).unwrap();
        env.reset(3);
        for _ in 0..10 {
            env.step(0).unwrap();
        }
        for (n, v) in SIGNAL_NAMES.iter().zip(env.signals()) {
            print!("{n}={v:.3} ");
        }
        println!("\n{name} obs {:?}", env.observation());
        let _ = sig(&env, "x");
    }
}
