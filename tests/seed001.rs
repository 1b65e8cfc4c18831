//! Seed 001's reward machines (scenarios/rewards/seed001/) on scripted approaches to the block: the
//! per-step trace of each, snapshotted, with the first steps computed by hand.

use std::fmt::Write;
use std::path::{Path, PathBuf};

use reward_fsm::Machine;
use robobo_sim::{ActionSpec, Env, StartHeading, Task, signal_index};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios")
}

fn machine(name: &str) -> Machine {
    let m = Machine::from_path(root().join(format!("rewards/seed001/{name}.ron"))).unwrap();
    assert!(m.warnings().is_empty(), "{name}: {:?}", m.warnings());
    m
}

/// The task file's arena, block, sensors and pusher, with the block 0.5 m dead ahead of the robot facing
/// +x, and scripted actions: 0 forward (50, 50) = 0.06 m a step; 1 spin (-50, 50) = 0.797 rad a step, so
/// four spins turn the robot round (182.7 degrees); 2 back (-50, -50).
fn scripted(task: &str) -> Task {
    let mut t = Task::from_path(root().join(format!("tasks/{task}.ron"))).unwrap();
    t.start_heading = StartHeading::Degrees(0.0);
    let block = t.block.as_mut().unwrap();
    block.distance = (0.5, 0.5);
    block.bearing_deg = 0.0;
    let action = |name: &str, left: f64, right: f64| ActionSpec {
        name: name.into(),
        left,
        right,
    };
    t.actions = vec![
        action("forward", 50.0, 50.0),
        action("spin", -50.0, 50.0),
        action("back", -50.0, -50.0),
    ];
    t
}

/// One scripted episode: `script` gives the action at each step (0-based) until the episode ends.
struct Trace {
    text: String,
    rewards: Vec<f64>,
    end: String,
}

fn run(task: &str, reward: &str, script: impl Fn(usize) -> usize) -> Trace {
    let task = scripted(task);
    let machine = machine(reward);
    let mut env = Env::new(&task).unwrap();
    let mut bound = machine.bind(env.signal_names(), 0.99).unwrap();
    env.reset(0);
    bound.reset_with(env.signals()).unwrap();
    let distance = signal_index("block_distance").unwrap();
    let names = ["contact", "contact_front", "contact_other", "wall_hit"].map(|n| signal_index(n).unwrap());
    let mut text = format!(
        "step action  block_d | {} | terminal | reward | contact front other wall | end\n",
        machine.term_names().join(" ")
    );
    let mut rewards = Vec::new();
    let mut step = 0;
    loop {
        let action = script(step);
        let sim = env.step(action).unwrap();
        let s = env.signals();
        let out = bound.step(s).unwrap();
        step += 1;
        let terms: Vec<String> = out.terms.iter().map(|t| format!("{t:+.4}")).collect();
        let end = match (&out.termination, sim.done()) {
            (Some(t), _) => format!("{:?}:{}", t.kind, t.reason),
            (None, true) => "sim only".to_string(),
            (None, false) => String::new(),
        };
        let flags: Vec<String> = names.iter().map(|&i| format!("{}", s[i])).collect();
        writeln!(
            text,
            "{step:>4} {:<7} {:.4} | {} | {:+.4} | {:+.4} | {} | {end}",
            task.actions[action].name,
            s[distance],
            terms.join(" "),
            out.terminal_reward,
            out.reward,
            flags.join(" "),
        )
        .unwrap();
        rewards.push(out.reward);
        if out.termination.is_some() || sim.done() {
            assert!(
                out.termination.is_some() && sim.done(),
                "the simulator and the machine end together"
            );
            return Trace { text, rewards, end };
        }
        assert!(step < 200, "the episode never ended");
    }
}

/// Every script starts with one forward step: the simulator's first physics step after a reset turns
/// the robot about its axle origin instead of its centre of mass (rapier computes the mass properties in
/// that step), so a first turning step moves the axle by about 1.8 cm; a straight step does not.
const TURN_ROUND: usize = 4;

fn approach_then(later: usize) -> impl Fn(usize) -> usize {
    move |step| match step {
        0 => 0,
        s if s <= TURN_ROUND => 1,
        _ => later,
    }
}

#[test]
fn toward_the_block_earns_win_each_step_then_the_touch_reward() {
    // Forward 0.06 m a step: distDelta = 0.06, avgGoalDelta = 0.006 after one step (> 0.005: no
    // stagnation), 0.0114 after two: +0.1 each. The 6 cm block slides into the 9 cm mouth, so the body's
    // front face (0.053 m ahead of the axle) meets the block's near face (0.4625-0.47 m) first, during
    // step 7 (0.053 + 7 x 0.06 = 0.473).
    let any = run("touch_any", "touch_any", |_| 0);
    assert!((any.rewards[0] - 0.1).abs() < 1e-12 && (any.rewards[1] - 0.1).abs() < 1e-12);
    assert_eq!(any.rewards.len(), 7);
    assert!((any.rewards[6] - 1.5).abs() < 1e-12, "15 x WIN alone");
    assert_eq!(any.end, "Terminated:touched");
    insta::assert_snapshot!("toward_touch_any", any.text);

    let front = run("touch_front", "touch_front", |_| 0);
    assert_eq!(front.rewards.len(), 7);
    assert!((front.rewards[6] - 2.5).abs() < 1e-12, "25 x WIN alone");
    assert_eq!(front.end, "Terminated:front_touch");
    insta::assert_snapshot!("toward_touch_front", front.text);
}

#[test]
fn backing_into_the_block_is_a_win_for_any_part_and_a_loss_for_the_front_only() {
    // One step forward (avgGoalDelta 0.006: WIN), then turning on the spot, which leaves the axle where
    // it is: distDelta = 0, avgGoalDelta decays to 0.0054 (WIN), 0.00486 (WIN, and now < 0.005: the
    // stagnation LOSS too, so 0). Backing (0.06 m a step toward the block) then pays WIN again; the back
    // (0.146 m behind the axle) meets the block's near face (0.4025-0.41 m from the axle) during backing
    // step 5 (0.146 + 5 x 0.06 = 0.446 > 0.4005).
    let script = approach_then(2);
    let any = run("touch_any", "touch_any", &script);
    assert!((any.rewards[0] - 0.1).abs() < 1e-12);
    assert!((any.rewards[1] - 0.1).abs() < 1e-12);
    assert!(any.rewards[2].abs() < 1e-12, "WIN + stagnation LOSS");
    assert!((any.rewards.last().unwrap() - 1.5).abs() < 1e-12);
    assert_eq!(any.end, "Terminated:touched");
    insta::assert_snapshot!("back_touch_any", any.text);

    let front = run("touch_front", "touch_front", &script);
    assert!(
        (front.rewards.last().unwrap() + 0.75).abs() < 1e-12,
        "7.5 x LOSS alone"
    );
    assert_eq!(front.end, "Terminated:other_touch");
    assert_eq!(front.rewards.len(), any.rewards.len());
    insta::assert_snapshot!("back_touch_front", front.text);

    // Without the stagnation penalty the slow turn is all WIN.
    let plain = run("touch_front", "touch_front_no_stagnation", &script);
    assert!((plain.rewards[2] - 0.1).abs() < 1e-12);
    insta::assert_snapshot!("back_touch_front_no_stagnation", plain.text);
}

#[test]
fn driving_away_pays_the_distance_scaled_loss_then_the_wall_ends_the_episode() {
    // Turned round, forward moves away from the block: avgGoalDelta = 0.9 x 0.006 x 0.9^4 - 0.1 x 0.06
    // = -0.00246 < 0 on the first step away: LOSS * 2 * 0.5 = -0.1, and |avgGoalDelta| < 0.005: -0.1
    // more. Then -0.2 x block_distance a step, growing with the distance; the wall, about 1 m from the
    // start, pays 10 x LOSS alone.
    let script = approach_then(0);
    let away = run("touch_any", "touch_any", &script);
    let first_away = TURN_ROUND + 1;
    assert!(
        (away.rewards[first_away] + 0.2).abs() < 2e-3,
        "{}",
        away.rewards[first_away]
    );
    assert_eq!(away.end, "Terminated:wall");
    assert!((away.rewards.last().unwrap() + 1.0).abs() < 1e-12);
    insta::assert_snapshot!("away_into_the_wall_touch_any", away.text);
    let plain = run("touch_any", "touch_any_no_stagnation", &script);
    assert!((plain.rewards[first_away] + 0.1).abs() < 2e-3);
    assert_eq!(plain.end, "Terminated:wall");
    insta::assert_snapshot!("away_into_the_wall_touch_any_no_stagnation", plain.text);
}

#[test]
fn stalling_after_an_approach_pays_win_unless_the_stagnation_penalty_cancels_it() {
    // One step forward, then spinning on the spot until the time limit: the axle stays, avgGoalDelta
    // decays as 0.006 x 0.9^n and stays positive, so the seed's rule pays WIN for standing still; from
    // the third step (|avgGoalDelta| < 0.005) the stagnation LOSS cancels it. Near step 80 the average
    // (about 1e-6 m) is down to the axle's micrometre jitter while spinning, and its sign, so WIN or
    // LOSS * 2 * distGoal, flickers (the snapshot). Step 100: the time limit's LOSS alone.
    let script = |step| usize::from(step > 0);
    let stalled = run("touch_front", "touch_front", script);
    assert_eq!(stalled.rewards.len(), 100);
    assert_eq!(stalled.end, "Truncated:time_limit");
    assert!((stalled.rewards[99] + 0.1).abs() < 1e-12);
    insta::assert_snapshot!("stalled_touch_front", stalled.text);
    let plain = run("touch_front", "touch_front_no_stagnation", script);
    assert!((plain.rewards[0] - 0.1).abs() < 1e-12);
    for (step, r) in plain.rewards[..79].iter().enumerate() {
        assert!(
            (r - 0.1).abs() < 1e-12,
            "step {}: WIN for standing still, got {r}",
            step + 1
        );
    }
    insta::assert_snapshot!("stalled_touch_front_no_stagnation", plain.text);
}

#[test]
fn every_seed001_machine_runs_on_both_touch_tasks_and_ends_with_the_simulator() {
    use agent::Environment;
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    for task in ["touch_any", "touch_front"] {
        let task = Task::from_path(root().join(format!("tasks/{task}.ron"))).unwrap();
        for reward in [
            "touch_any",
            "touch_any_no_stagnation",
            "touch_front",
            "touch_front_no_stagnation",
        ] {
            let mut env = robobo_compose::ShapedTask::new(&task, &machine(reward), 0.99, false).unwrap();
            for episode in 0..5 {
                env.reset(episode).unwrap();
                let mut steps = 0;
                loop {
                    let step = env.step(rng.random_range(0..env.num_actions())).unwrap();
                    steps += 1;
                    assert!(step.reward.is_finite());
                    if step.terminated || step.truncated {
                        break;
                    }
                }
                assert!(steps <= 100, "{reward} on {}: {steps} steps", task.name);
                // Every end of the simulator's episode (contact, wall, time limit) is one of the
                // machine's terminals: it never ends without paying the seed's terminal reward.
                assert!(
                    env.machine().episode_stats().termination.is_some(),
                    "{reward} on {}: ended by {} without a terminal",
                    task.name,
                    env.end()
                );
            }
        }
    }
}

#[test]
fn the_study_gives_the_same_numbers_on_one_thread_or_two() {
    use robobo_repro::seed001::{Seed001Options, run_seed001};
    let dir = tempfile::tempdir().unwrap();
    let run = |jobs: usize| {
        let mut options = Seed001Options {
            seeds: 2,
            episodes: 100,
            jobs,
            scenarios: root(),
            out: dir.path().join(format!("jobs{jobs}")),
            ..Seed001Options::default()
        };
        options.cells.retain(|c| c.task == "touch_any");
        let report = run_seed001(&options).unwrap();
        assert_eq!(report.runs.len(), 4, "2 cells x 2 seeds");
        std::fs::read_to_string(options.out.join("episodes.csv")).unwrap()
    };
    let one = run(1);
    assert_eq!(one.lines().count(), 1 + 4 * 100);
    assert_eq!(one, run(2));
    for name in ["summary.csv", "seed001.md", "accuracy.png"] {
        assert!(dir.path().join("jobs1").join(name).is_file(), "{name}");
    }
    // Both tables have as many fields in every row as their headers name.
    let summary = std::fs::read_to_string(dir.path().join("jobs1/summary.csv")).unwrap();
    assert!(summary.starts_with(
        "task,reward,target,runs,reached,median_episodes,min_episodes,max_episodes,final_accuracy,greedy_success\n"
    ));
    for table in [&one, &summary] {
        let mut reader = csv::Reader::from_reader(table.as_bytes());
        let width = reader.headers().unwrap().len();
        for record in reader.records() {
            assert_eq!(record.unwrap().len(), width);
        }
    }
    assert!(one.starts_with("task,reward,seed,episode,success,return,steps,accuracy\n"));
}
