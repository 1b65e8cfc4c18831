//! Seed 000: the three grasp reward machines traced through a successful, a dropped and a crushed grasp
//! (insta snapshots), hand-computed rewards, and a small run of `robobo-lab repro seed000`.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use agent::FiniteMdp;
use robobo_repro::{GraspMdp, Seed000Options, run_seed000};
use robobo_sim::GraspTask;

fn scenarios() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios")
}

fn task() -> GraspTask {
    GraspTask::from_path(scenarios().join("tasks/grasp.ron")).unwrap()
}

fn machine(name: &str) -> reward_fsm::Machine {
    reward_fsm::Machine::from_path(scenarios().join(format!("rewards/grasp/{name}.ron"))).unwrap()
}

/// The three grasps, as (label, pressure level, speed level), whatever the jitter (0.05): 0.65 at 0.25 m/s
/// is held intact (0.55 + 0.05 <= 0.65 <= 0.70 - 0.05); 0.35 at 0.25 m/s slips (0.35 < 0.55 - 0.05);
/// 0.80 crushes (0.80 > 0.70 + 0.05).
const GRASPS: [(&str, usize, usize); 3] = [("success", 3, 4), ("dropped", 1, 4), ("crushed", 4, 4)];

fn trace(name: &str) -> String {
    let mut mdp = GraspMdp::new(&task(), &machine(name), 0.95, 0.0).unwrap();
    let mut out = String::new();
    for (label, pressure, speed) in GRASPS {
        let state = mdp.reset(5).unwrap();
        writeln!(out, "{label}: start in state {state}").unwrap();
        for action in [pressure, speed, 0] {
            let step = mdp.step(action).unwrap();
            let t = mdp.last_step().unwrap();
            writeln!(
                out,
                "  action {} in {:<12} reward {:>7.4} cost {:.2} s{}{}",
                t.action,
                t.phase,
                t.reward,
                step.cost,
                t.transition
                    .as_ref()
                    .map_or(String::new(), |n| format!(" -> {n}")),
                t.end.as_ref().map_or(String::new(), |n| format!(" END {n}")),
            )
            .unwrap();
            if step.done {
                break;
            }
        }
        writeln!(out, "  outcome {:?}", mdp.env().outcome()).unwrap();
    }
    out
}

#[test]
fn combined_trace() {
    insta::assert_snapshot!(trace("combined"));
}

#[test]
fn split_pickup_first_trace() {
    insta::assert_snapshot!(trace("split_pickup_first"));
}

#[test]
fn split_not_crushed_first_trace() {
    insta::assert_snapshot!(trace("split_not_crushed_first"));
}

#[test]
fn rewards_and_costs_by_hand() {
    // Combined, success: closing costs 0.5 s of time (-0.05); the lift at 0.25 m/s takes 0.8 s and the band
    // pays 1: 1 - 0.08 = 0.92; the machine ends the attempt there, so the cost adds the 0.5 s return and
    // the 0.4 s reward computation.
    let mut mdp = GraspMdp::new(&task(), &machine("combined"), 0.95, 0.4).unwrap();
    assert_eq!(mdp.num_states(), 21);
    mdp.reset(5).unwrap();
    let close = mdp.step(3).unwrap();
    assert!((close.reward + 0.05).abs() < 1e-12 && (close.cost - 0.9).abs() < 1e-12 && !close.done);
    let lift = mdp.step(4).unwrap();
    assert!((lift.reward - 0.92).abs() < 1e-12, "{lift:?}");
    assert!((lift.cost - (0.8 + 0.4 + 0.5)).abs() < 1e-12 && lift.done);
    // Split, pick-up first, crushed: 0.5 - 0.08 on the lift (picked up), then 0 - 0.05 on the return.
    let mut mdp = GraspMdp::new(&task(), &machine("split_pickup_first"), 0.95, 0.2).unwrap();
    assert_eq!(mdp.num_states(), 42);
    mdp.reset(5).unwrap();
    mdp.step(4).unwrap();
    let lift = mdp.step(4).unwrap();
    assert!((lift.reward - 0.42).abs() < 1e-12 && !lift.done);
    // The learner's state carries the phase: Up with touch bucket 8, phase 1 (not_crushed).
    assert_eq!(lift.state, (1 + 10 + 8) * 2 + 1);
    let back = mdp.step(0).unwrap();
    assert!((back.reward + 0.05).abs() < 1e-12 && back.done);
}

#[test]
fn the_study_runs_small_and_is_reproducible() {
    let dir = tempfile::tempdir().unwrap();
    let options = Seed000Options {
        trials: 3,
        out: dir.path().join("seed000"),
        scenarios: scenarios(),
        budget_seconds: 60.0,
        complexity_sizes: vec![4, 8],
        complexity_repeats: 1,
        ..Seed000Options::default()
    };
    let report = run_seed000(&options).unwrap();
    assert_eq!(report.trials.len(), 9);
    assert_eq!(report.designs.len(), 3);
    assert_eq!(report.comparisons.len(), 3);
    // Three budgets, each with the combined reward's own cost (0.4 s) and an equal one (0.2 s); the
    // combined design against the two others.
    assert_eq!(report.sweep.len(), 6);
    assert!(
        report
            .sweep
            .iter()
            .all(|r| r.comparisons.len() == 2 && r.comparisons[0].a == "combined")
    );
    assert_eq!(
        report
            .sweep
            .iter()
            .map(|r| (r.budget_seconds, r.first_reward_seconds))
            .collect::<Vec<_>>(),
        vec![
            (60.0, 0.4),
            (60.0, 0.2),
            (120.0, 0.4),
            (120.0, 0.2),
            (180.0, 0.4),
            (180.0, 0.2)
        ]
    );
    for name in [
        "trials.csv",
        "summary.csv",
        "tests.csv",
        "sweep.csv",
        "complexity.csv",
        "seed000.md",
        "pickup_times.png",
        "complexity.png",
    ] {
        let path = options.out.join(name);
        assert!(std::fs::metadata(&path).unwrap().len() > 0, "{}", path.display());
    }
    // Every table's rows are as wide as its header.
    for name in [
        "trials.csv",
        "summary.csv",
        "tests.csv",
        "sweep.csv",
        "complexity.csv",
    ] {
        let text = std::fs::read_to_string(options.out.join(name)).unwrap();
        let mut reader = csv::Reader::from_reader(text.as_bytes());
        let width = reader.headers().unwrap().len();
        for record in reader.records() {
            assert_eq!(record.unwrap().len(), width, "{name}");
        }
    }
    let csv = std::fs::read_to_string(options.out.join("trials.csv")).unwrap();
    assert_eq!(csv.lines().count(), 10);
    // A costlier reward buys fewer attempts: the combined design's 0.4 s per step against 0.2 s.
    let attempts = |design: &str| {
        report
            .designs
            .iter()
            .find(|d| d.design == design)
            .unwrap()
            .mean_attempts
    };
    assert!(
        attempts("combined") < attempts("split_pickup_first"),
        "{:?}",
        report.designs
    );
    for t in &report.trials {
        // 60 s at 1.8 s or more of robot time per attempt: at most 34 attempts; at least 60 / (4 + 1 + 1.2).
        assert!((9..=34).contains(&t.practice_attempts), "{t:?}");
        assert!(t.pickup_seconds >= 1.3 - 1e-12, "{t:?}");
    }
    // Same options, same trials (the timings of the complexity table aside).
    let again = run_seed000(&Seed000Options {
        out: dir.path().join("again"),
        ..options.clone()
    })
    .unwrap();
    assert_eq!(again.trials, report.trials);
    let error = run_seed000(&Seed000Options { trials: 1, ..options })
        .unwrap_err()
        .to_string();
    assert_eq!(error, "--trials must be at least 2 for a variance (got 1)");
}
