//! Every file under `scenarios/` loads, validates and runs: a new scenario is tested by existing.

use std::path::{Path, PathBuf};

use agent::Environment;
use rand::{Rng, SeedableRng};
use robobo_compose::ShapedTask;
use robobo_compose::{Kind, Scenarios};
use robobo_runner::Preset;

fn scenarios() -> Scenarios {
    Scenarios::new(Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios"))
}

fn files(kind: Kind) -> Vec<PathBuf> {
    let s = scenarios();
    s.names(kind)
        .iter()
        .map(|n| s.resolve(kind, n).unwrap())
        .collect()
}

#[test]
fn every_reward_machine_binds_to_every_task_and_pays_finite_rewards() {
    // Seed 000's grasp task is not an arena: its own loader, and its own machines (the next test).
    let tasks: Vec<robobo_sim::Task> = files(Kind::Task)
        .iter()
        .filter(|p| !p.ends_with("grasp.ron"))
        .map(|p| robobo_sim::Task::from_path(p).unwrap())
        .collect();
    let machines: Vec<reward_fsm::Machine> = files(Kind::Reward)
        .iter()
        .map(|p| reward_fsm::Machine::from_path(p).unwrap())
        .collect();
    assert!(
        tasks.len() >= 3 && machines.len() >= 3,
        "the paper's three tasks and three reward functions"
    );
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    for task in &tasks {
        for machine in &machines {
            assert!(
                machine.warnings().is_empty(),
                "{}: {:?}",
                machine.origin(),
                machine.warnings()
            );
            for phase_observation in [false, true] {
                let mut env = ShapedTask::new(task, machine, 0.99, phase_observation).unwrap();
                env.reset(3).unwrap();
                let mut steps = 0;
                for _ in 0..60 {
                    let step = env.step(rng.random_range(0..env.num_actions())).unwrap();
                    steps += 1;
                    assert!(
                        step.reward.is_finite(),
                        "{} on {}: reward {}",
                        machine.origin(),
                        task.origin,
                        step.reward
                    );
                    assert!(env.observation().iter().all(|v| v.is_finite()));
                    if step.terminated || step.truncated {
                        break;
                    }
                }
                let stats = env.machine().episode_stats();
                assert_eq!(stats.phase_steps.iter().sum::<u64>(), steps);
                if phase_observation {
                    let hot: Vec<f32> = env.observation()[env.sim().observation_len()..].to_vec();
                    assert_eq!(hot.iter().sum::<f32>(), 1.0, "one-hot phase {hot:?}");
                }
            }
        }
    }
}

#[test]
fn every_grasp_machine_binds_to_the_grasp_task_and_pays_finite_rewards() {
    let task = robobo_sim::GraspTask::from_path(scenarios().resolve(Kind::Task, "grasp").unwrap()).unwrap();
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/rewards/grasp");
    let mut machines: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "ron"))
        .collect();
    machines.sort();
    assert_eq!(machines.len(), 3, "combined and the two split designs");
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    for path in machines {
        let machine = reward_fsm::Machine::from_path(&path).unwrap();
        assert!(
            machine.warnings().is_empty(),
            "{}: {:?}",
            machine.origin(),
            machine.warnings()
        );
        let mut mdp = robobo_repro::GraspMdp::new(&task, &machine, 0.95, 0.0).unwrap();
        for episode in 0..20 {
            agent::FiniteMdp::reset(&mut mdp, episode).unwrap();
            let mut done = false;
            for _ in 0..3 {
                let action = rng.random_range(0..agent::FiniteMdp::num_actions(&mdp));
                let step = agent::FiniteMdp::step(&mut mdp, action).unwrap();
                assert!(
                    step.reward.is_finite() && step.cost > 0.0,
                    "{}: {step:?}",
                    path.display()
                );
                assert!(step.done || step.state < agent::FiniteMdp::num_states(&mdp));
                if step.done {
                    done = true;
                    break;
                }
            }
            assert!(done, "{}: an attempt is at most three steps", path.display());
        }
    }
}

#[test]
fn every_agent_setting_and_grid_preset_loads() {
    for path in files(Kind::Agent) {
        agent::DqnConfig::from_path(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    }
    let grids = files(Kind::Grid);
    assert!(grids.iter().any(|p| p.ends_with("quick.ron")) && grids.iter().any(|p| p.ends_with("paper.ron")));
    for path in grids {
        let preset = Preset::load(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        robobo_runner::validate(preset, &scenarios()).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    }
}

#[test]
fn an_unknown_name_lists_the_known_ones() {
    let error = scenarios()
        .resolve(Kind::Reward, "ground_truht")
        .unwrap_err()
        .to_string();
    assert_eq!(
        error,
        "unknown reward \"ground_truht\" (known: ground_truth, observation, state_machine); or give a path to a .ron file"
    );
}

#[test]
fn a_machine_that_reads_a_signal_the_task_lacks_is_refused_before_training() {
    let machine = reward_fsm::Machine::from_ron_str(
        r#"Machine(signals: {"battery_level": Number}, initial: "a",
            phases: [Phase(name: "a", terms: [Term(name: "t", weight: 1.0, expr: "battery_level")])])"#,
        "battery.ron",
    )
    .unwrap();
    let task = robobo_sim::Task::from_path(scenarios().resolve(Kind::Task, "avoid").unwrap()).unwrap();
    let error = ShapedTask::new(&task, &machine, 0.99, false)
        .err()
        .unwrap()
        .to_string();
    assert!(error.contains("battery_level"), "{error}");
}

/// The scenario files are compiled into the binary: `grid` run from a directory without `scenarios/`
/// (outside the repository) finds the smoke preset and every task, reward and agent it names, and an
/// unknown name lists the built-in names.
#[test]
fn the_binary_finds_its_scenarios_from_any_directory() {
    let dir = tempfile::tempdir().unwrap();
    let mut grid = std::process::Command::new(env!("CARGO_BIN_EXE_robobo-lab"));
    grid.current_dir(dir.path())
        .args(["grid", "--preset", "smoke", "--jobs", "2"]);
    let output = crate::grid::succeed(&mut grid);
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(stdout.starts_with("9 runs finished"), "{stdout}");
    assert!(dir.path().join("runs/smoke/report.html").is_file());
    assert!(!dir.path().join("scenarios").exists());

    let unknown = std::process::Command::new(env!("CARGO_BIN_EXE_robobo-lab"))
        .current_dir(dir.path())
        .args(["grid", "--preset", "quik"])
        .output()
        .unwrap();
    assert!(!unknown.status.success());
    let stderr = String::from_utf8_lossy(&unknown.stderr);
    assert!(
        stderr.contains(r#"unknown preset "quik" (known: deploy, deploy-smoke, paper, quick, smoke)"#),
        "{stderr}"
    );
}
