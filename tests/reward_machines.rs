//! The office world of the reference implementation of reward machines under reward-fsm's imports of its
//! machines: a hand-traced episode, counterfactual experience against the real step, the exact optimal
//! normalisers against the reference's Monte Carlo ones, and a small run of `repro reward-machines`.

use agent::{CounterfactualMdp, FiniteMdp};
use robobo_repro::office::{self, OfficeTask, OfficeWorld};
use robobo_repro::reward_machines::{Method, RewardMachinesArgs, RunOutcome, Setting, run_one, run_study};

const UP: usize = 0;
const RIGHT: usize = 1;
const DOWN: usize = 2;
const LEFT: usize = 3;

#[test]
fn task_t1_traced_by_hand_with_and_without_shaping() {
    // t1: get coffee (f), then reach the office (g); a decoration (n) ends the episode.
    let plain = office::office_machine("t1", None).unwrap();
    let mut task = OfficeTask::new(std::slice::from_ref(&plain), 0.9, true).unwrap();
    assert_eq!(task.num_phases(), 2);
    assert_eq!(task.reset(0).unwrap(), OfficeWorld::start() * 2);
    // (2,1) -> (1,1) a -> (1,2) -> (1,3) through the door at x = 1, then up onto the decoration (1,4):
    // falls off the machine in u0, paying 0.
    let mut path = Vec::new();
    for action in [LEFT, UP, UP] {
        let step = task.step(action).unwrap();
        assert!(!step.done && step.reward == 0.0);
        path.push(OfficeWorld::coordinates(step.state / 2));
    }
    assert_eq!(path, [(1, 1), (1, 2), (1, 3)]);
    let step = task.step(UP).unwrap();
    assert!(step.done && step.reward == 0.0);

    // The coffee at (3, 6), then the office (4, 4) below it: the office's room opens only upwards (x = 4),
    // the coffee's room only sideways in row 7, so: (1,1) (1,2) (1,3) (2,3) (2,4) (2,5) (1,5) (1,6) (2,6)
    // (2,7) (3,7) (3,6) coffee, (4,6) (4,5) (4,4) office: 15 steps paying 1 on the last.
    let route = [
        LEFT, UP, UP, RIGHT, UP, UP, LEFT, UP, RIGHT, UP, RIGHT, DOWN, RIGHT, DOWN, DOWN,
    ];
    task.reset(0).unwrap();
    let (mut rewards, mut phases, mut cells) = (Vec::new(), Vec::new(), Vec::new());
    for &a in &route {
        let step = task.step(a).unwrap();
        rewards.push(step.reward);
        phases.push(step.state % 2);
        cells.push(OfficeWorld::coordinates(step.state / 2));
        assert_eq!(step.done, rewards.len() == route.len());
    }
    assert_eq!(cells[11], (3, 6));
    assert_eq!(cells[14], (4, 4));
    assert_eq!(rewards.iter().sum::<f64>(), 1.0);
    assert_eq!(rewards[14], 1.0);
    assert_eq!(phases, [0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 1, 1, 1, 1]);
    assert_eq!(task.unshaped_return(), 1.0);

    // The reference's quirk: with the coffee, a decoration pays t1's terminal reward too. The coffee at
    // (8, 2) is 9 steps away, the decoration (7, 1) two more: 11 steps paying 1 (the optimal policy's).
    task.reset(0).unwrap();
    let quirk = [RIGHT, UP, RIGHT, RIGHT, DOWN, RIGHT, UP, RIGHT, RIGHT, DOWN, LEFT];
    let steps: Vec<_> = quirk.iter().map(|&a| task.step(a).unwrap()).collect();
    assert_eq!(OfficeWorld::coordinates(steps[8].state / 2), (8, 2));
    assert_eq!(steps[8].state % 2, 1);
    assert!(steps[10].done && steps[10].reward == 1.0);
    assert!(steps[..10].iter().all(|s| !s.done && s.reward == 0.0));

    // The 15-step route shaped (Phi(u0) = -0.9, Phi(u1) = -1): staying in u0 pays 0.9 * -0.9 + 0.9 =
    // 0.09, taking the coffee 0.9 * -1 + 0.9 = 0, staying in u1 0.1, the office 1 + 0 - (-1) = 2. The
    // unshaped return stays 1.
    let shaped = office::office_machine("t1", Some(0.9)).unwrap();
    let mut task = OfficeTask::new(&[shaped], 0.9, false).unwrap();
    task.reset(0).unwrap();
    let got: Vec<f64> = route.iter().map(|&a| task.step(a).unwrap().reward).collect();
    let mut want = vec![0.09; 11];
    want.extend([0.0, 0.1, 0.1, 2.0]);
    for (g, w) in got.iter().zip(&want) {
        assert!((g - w).abs() < 1e-12, "{got:?}");
    }
    assert!((task.unshaped_return() - 1.0).abs() < 1e-12);
}

#[test]
fn counterfactuals_cover_every_phase_of_every_machine_and_include_the_real_step() {
    let machines: Vec<_> = ["t1", "t2", "t3", "t4"]
        .iter()
        .map(|t| office::office_machine(t, None).unwrap())
        .collect();
    let mut task = OfficeTask::new(&machines, 0.9, true).unwrap();
    assert_eq!(task.num_phases(), 2 + 2 + 4 + 4);
    // The third episode runs t3 (phases numbered from 4).
    for _ in 0..3 {
        task.reset(0).unwrap();
    }
    assert_eq!(task.active(), 2);
    let mut state = task.reset(0).unwrap();
    assert_eq!(task.active(), 3);
    // t4: a at (1, 1) first.
    for action in [LEFT, UP] {
        let step = task.step(action).unwrap();
        let experiences = task.counterfactuals();
        assert_eq!(experiences.len(), 12);
        let real = experiences
            .iter()
            .find(|e| e.state == state)
            .expect("the real step is among the counterfactuals");
        assert_eq!(
            (real.reward, real.next_state, real.done),
            (step.reward, step.state, step.done)
        );
        state = step.state;
    }
    // After `a` t4 is in its phase u1 (global 8 + 1).
    assert_eq!(state % 12, 9);
    // From (1, 2) going up to (1, 3): nothing holds; every machine stays in every phase.
    let step = task.step(UP).unwrap();
    for e in task.counterfactuals() {
        assert_eq!(e.next_state % 12, e.state % 12);
        assert_eq!(e.next_state / 12, step.state / 12);
        assert!(!e.done);
    }
    // Onto the decoration (1, 4): every phase of every machine falls off; t1's u1 pays 1 there (the
    // reference's lookup of the reward under the terminal id), as do t2's u1, t3's u4 and t4's u3.
    task.step(UP).unwrap();
    let paying: Vec<usize> = task
        .counterfactuals()
        .iter()
        .filter(|e| e.reward != 0.0)
        .map(|e| e.state % 12)
        .collect();
    assert!(task.counterfactuals().iter().all(|e| e.done));
    assert_eq!(paying, [1, 3, 4 + 3, 8 + 3]);
}

#[test]
fn the_exact_normalisers_agree_with_the_references_monte_carlo_ones() {
    // The reference's values: 1,000,000 episodes of test_optimal_policies.py over the four tasks in
    // turn, 250,000 each; its error is the per-episode sd / 500.
    for (i, task) in ["t1", "t2", "t3", "t4"].iter().enumerate() {
        let optimal =
            office::optimal_arps(&office::office_machine(task, None).unwrap(), 0.9, 0.1, 1000).unwrap();
        let reference = Setting::Multi.reference_optimal()[i];
        let standard_error = optimal.arps_sd / 500.0;
        assert!(
            (optimal.arps - reference).abs() < 4.0 * standard_error,
            "{task}: {} vs {reference} (se {standard_error})",
            optimal.arps
        );
    }
    // t1 by hand: the greedy path takes 11 steps; v* = 0.9^10 at the start.
    let t1 = office::optimal_arps(&office::office_machine("t1", None).unwrap(), 0.9, 0.0, 1000).unwrap();
    assert_eq!(t1.greedy_steps, 11);
    assert!((t1.start_value - 0.9f64.powi(10)).abs() < 1e-12);
    assert!((t1.arps - 1.0 / 11.0).abs() < 1e-15);
    assert_eq!(t1.arps_sd, 0.0);
}

#[test]
fn runs_are_reproducible_and_crm_learns_the_four_tasks_faster() {
    let a = run_one(Setting::Multi, Method::Crm, 3, 20_000).unwrap();
    assert_eq!(
        a,
        RunOutcome {
            seconds: a.seconds,
            ..run_one(Setting::Multi, Method::Crm, 3, 20_000).unwrap()
        }
    );
    assert_eq!(a.updates, 12 * a.steps);
    let b = run_one(Setting::Multi, Method::Ql, 3, 20_000).unwrap();
    assert_eq!(b.updates, b.steps);
    let successes = |r: &RunOutcome| r.episodes.iter().filter(|e| e.1 > 0.0).count();
    assert!(
        successes(&a) > 2 * successes(&b),
        "{} vs {}",
        successes(&a),
        successes(&b)
    );
}

#[test]
fn a_small_study_writes_every_file() {
    let dir = tempfile::tempdir().unwrap();
    let args = RewardMachinesArgs {
        seeds: 2,
        steps: 5000,
        jobs: 1,
        out: dir.path().to_path_buf(),
    };
    let report = run_study(&args).unwrap();
    assert_eq!(report.comparisons.len(), 8);
    assert_eq!(report.figures.len(), 8);
    for name in [
        "curves.csv",
        "runs.csv",
        "optimal.csv",
        "reward_machines.md",
        "reward_machines.png",
    ] {
        let path = dir.path().join(name);
        assert!(std::fs::metadata(&path).unwrap().len() > 0, "{name}");
    }
    let runs = std::fs::read_to_string(dir.path().join("runs.csv")).unwrap();
    assert_eq!(runs.lines().count(), 1 + 2 * 4 * 2);
    let curves = std::fs::read_to_string(dir.path().join("curves.csv")).unwrap();
    assert!(
        curves.starts_with(
            "setting,method,thousand_steps,p25,p50,p75,published_p25,published_p50,published_p75"
        )
    );
    // 5 ticks of ours at most, 99 published, per (setting, method).
    assert_eq!(curves.lines().count(), 1 + 8 * 99);
    let md = std::fs::read_to_string(dir.path().join("reward_machines.md")).unwrap();
    assert!(md.contains("| office-single | crm-rs |"));
}

/// Counterfactual experience on Robobo: push_home under RF3 with its phase observed.
#[test]
fn shaped_task_counterfactuals_are_every_phase_and_include_the_real_step() {
    use agent::Environment;
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios");
    let task = robobo_sim::Task::from_path(root.join("tasks/push_home.ron")).unwrap();
    let machine = reward_fsm::Machine::from_path(root.join("rewards/state_machine.ron")).unwrap();
    let without_phase = robobo_compose::ShapedTask::new(&task, &machine, 0.99, false).unwrap();
    let error = without_phase.with_counterfactuals().err().unwrap().to_string();
    assert!(error.contains("phase_observation"), "{error}");

    let mut env = robobo_compose::ShapedTask::new(&task, &machine, 0.99, true)
        .unwrap()
        .with_counterfactuals()
        .unwrap();
    let phases = machine.num_phases();
    let sim_len = env.observation_len() - phases;
    env.reset(4).unwrap();
    for &action in [0, 0, 1, 0, 2, 0].iter().cycle().take(60) {
        let before = env.observation().to_vec();
        let phase = env.machine().phase();
        let step = env.step(action).unwrap();
        let experiences = env.counterfactuals().unwrap();
        assert_eq!(experiences.len(), phases);
        for u in 0..phases {
            let (o, _, next, _) = experiences.get(u).unwrap();
            assert_eq!(&o[..sim_len], &before[..sim_len]);
            assert_eq!(&next[..sim_len], &env.observation()[..sim_len]);
            let one_hot: Vec<f32> = (0..phases).map(|i| f32::from(u8::from(i == u))).collect();
            assert_eq!(&o[sim_len..], &one_hot[..]);
            assert_eq!(next[sim_len..].iter().sum::<f32>(), 1.0);
        }
        // The real phase's experience is the step itself.
        let (o, reward, next, terminated) = experiences.get(phase).unwrap();
        assert_eq!(o, &before[..]);
        assert_eq!((reward, terminated), (step.reward, step.terminated));
        assert_eq!(next, env.observation());
        if step.terminated || step.truncated {
            break;
        }
    }
}

#[test]
fn the_push_home_preset_validates_and_a_tiny_crm_grid_trains() {
    use robobo_compose::{Kind, Scenarios};
    use robobo_runner::{Preset, runs_of, validate};
    let scenarios = Scenarios::new(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios"));
    let path = scenarios
        .resolve(Kind::Grid, "reward_machines/push_home")
        .unwrap();
    let grid = validate(Preset::load(&path).unwrap(), &scenarios).unwrap();
    let mut labels: Vec<String> = runs_of(&grid.preset)
        .into_iter()
        .filter(|k| k.seed == 0)
        .map(|k| {
            let setup = grid.setup(k.clone());
            format!("{} {}", k.reward.label(), setup.agent.counterfactual)
        })
        .collect();
    labels.sort();
    assert_eq!(
        labels,
        [
            "state_machine false",
            "state_machine_automatic_shaping false",
            "state_machine_with_phase false",
            "state_machine_with_phase_crm true",
        ]
    );
    assert_eq!(runs_of(&grid.preset).len(), 40);

    // The CRM cell for 3 episodes through the real binary.
    let temp = tempfile::tempdir().unwrap();
    let out = temp.path().join("out");
    let preset = temp.path().join("crm.ron");
    std::fs::write(
        &preset,
        r#"(
    tasks: ["push_home"],
    rewards: [(machine: "state_machine", phase_observation: true, counterfactual: true)],
    seeds: 1,
    agent: "quick",
    episodes: {"push_home": 3},
    eval_episodes: 1,
    gifs: false,
)"#,
    )
    .unwrap();
    let output = std::process::Command::new(env!("CARGO_BIN_EXE_robobo-lab"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args(["grid", "--jobs", "1", "--preset"])
        .arg(&preset)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let run = out.join("runs/push_home__state_machine_with_phase_crm__s0");
    let config = std::fs::read_to_string(run.join("config.ron")).unwrap();
    assert!(config.contains("counterfactual: true"), "{config}");
    assert!(run.join("result.json").is_file());

    // Without the phase observed, counterfactual experience is refused before training.
    std::fs::write(
        &preset,
        r#"(tasks: ["push_home"], rewards: [(machine: "state_machine", counterfactual: true)], seeds: 1,
            agent: "quick", episodes: {"push_home": 3}, eval_episodes: 1)"#,
    )
    .unwrap();
    let grid = validate(Preset::load(&preset).unwrap(), &scenarios);
    let error = grid.err().unwrap().to_string();
    assert!(error.contains("phase_observation"), "{error}");
}
