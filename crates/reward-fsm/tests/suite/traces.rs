//! Phase traces of scripted signal sequences through seed 002's four-phase machine (gamma 0.9).
//! Each script's rewards are also checked against values worked out by hand in the comments.

use reward_fsm::{Counterfactual, RuleKind, StepError, TerminalKind};

use crate::common::{ENV_SIGNALS, World, assert_rewards, run_script, seed002};

const GAMMA: f64 = 0.9;

/// Centre (with dwell) -> approach -> carry (bonus + on-enter) -> deliver (on-enter, shaping) -> delivered.
#[test]
fn delivery_path_through_all_four_phases() {
    let machine = seed002();
    let mut bound = machine.bind(&ENV_SIGNALS, GAMMA).unwrap();
    let mut world = World::new();
    bound.reset_with(&world.values).unwrap();
    let script: &[&[(&str, f64)]] = &[
        // centring 0.10 - 20/200 = 0; oscillation -0.5 * |100 - 0| / 400 = -0.125
        &[
            ("red_left", 20.0),
            ("red_center", 10.0),
            ("wheel_left", 50.0),
            ("wheel_right", -50.0),
        ],
        // centring 0.35 - 4/200 = 0.33; oscillation -0.5 * |0 - 100| / 400 = -0.125; "centred" holds (1 of 2)
        &[
            ("red_left", 8.0),
            ("red_center", 35.0),
            ("red_right", 4.0),
            ("wheel_left", 30.0),
            ("wheel_right", 30.0),
        ],
        // centring 0.33, no oscillation; "centred" has held 2 steps: -> approach
        &[],
        // forward 0.2; closer 0.05 * (50 - 35) = 0.75
        &[("red_center", 50.0), ("wheel_left", 40.0), ("wheel_right", 40.0)],
        // forward 0.2; closer 0.05 * 10 = 0.5; "grabbed": bonus 0.5 + carry's on_enter 1.0
        &[
            ("red_center", 60.0),
            ("red_bottom", 1.0),
            ("block_in_pusher", 1.0),
        ],
        // holding 0.1; curving -0.1 * 20/200 = -0.01; collision -1
        &[("wheel_right", 20.0), ("collided", 1.0)],
        // holding 0.1; "goal_seen": deliver's on_enter 2.0; shaping 0.9 * -2.0 - 0 = -1.8
        &[
            ("wheel_right", 40.0),
            ("collided", 0.0),
            ("green_center", 10.0),
            ("target_distance", 2.0),
        ],
        // goal_visible 0.01 * 30 = 0.3; holding 0.1; shaping 0.9 * -1.5 - (-2.0) = 0.65
        &[
            ("green_center", 20.0),
            ("green_bottom", 10.0),
            ("target_distance", 1.5),
        ],
        // 0.3 + 0.1; terminal "delivered" +10; Phi(next) = 0 after termination: shaping 0 - (-1.5) = 1.5
        &[("delivered", 1.0), ("target_distance", 1.0)],
    ];
    let (trace, rewards) = run_script(&mut bound, &mut world, script);
    assert_rewards(
        &rewards,
        &[-0.125, 0.205, 0.33, 0.95, 2.2, -0.91, 0.3, 1.05, 11.9],
    );
    insta::assert_snapshot!("delivery_path", trace);

    let stats = bound.episode_stats();
    assert_eq!(stats.steps, 9);
    assert_eq!(stats.phase_steps, vec![3, 2, 2, 2]);
    assert_eq!(stats.transitions, 3);
    assert_eq!(stats.termination, Some((TerminalKind::Terminated, 0)));
    assert!((stats.reward - rewards.iter().sum::<f64>()).abs() < 1e-12);
    assert!((stats.bonus - 3.5).abs() < 1e-12);
    assert!((stats.shaping - (-1.8 + 0.65 + 1.5)).abs() < 1e-12);
    let collision = machine
        .term_names()
        .iter()
        .position(|n| n == "collision")
        .unwrap();
    assert_eq!(stats.term_sums[collision], -1.0);
    assert!(
        matches!(bound.step(&world.values), Err(StepError::EpisodeOver { terminal }) if terminal == "delivered")
    );
}

/// Both fallbacks, a fallback's dwell interrupted, and fallback priority over a later fallback.
#[test]
fn fallbacks_object_lost_and_goal_lost() {
    let machine = seed002();
    let mut bound = machine.bind(&ENV_SIGNALS, GAMMA).unwrap();
    let mut world = World::new();
    bound.reset_with(&world.values).unwrap();
    let script: &[&[(&str, f64)]] = &[
        &[("red_center", 40.0)], // 0.4, centred 1 of 2
        &[],                     // 0.4, -> approach
        // closer 0.05 * 0 = 0; "grabbed" -> carry: 0.5 + 1.0
        &[("red_bottom", 1.0), ("block_in_pusher", 1.0)],
        &[("block_in_pusher", 0.0)], // carry, 0 (holding 0); object_lost 1 of 2
        &[("block_in_pusher", 1.0)], // holding 0.1; dwell interrupted
        &[("block_in_pusher", 0.0)], // 0; object_lost 1 of 2
        &[],                         // 0; object_lost 2 of 2 -> centre (no bonus)
        &[("block_in_pusher", 1.0)], // centre 0.4, centred 1 of 2
        &[],                         // 0.4 -> approach
        &[],                         // approach 0 -> carry +1.5
        // holding 0.1; goal_seen -> deliver +2.0; shaping 0.9 * -3 = -2.7
        &[("green_center", 10.0), ("target_distance", 3.0)],
        // deliver: holding 0.1; goal_lost -> carry +1.0 (carry's on_enter); shaping 0 - (-3) = 3
        &[("green_center", 0.0)],
        // carry: holding 0.1; goal_seen -> deliver +2.0; shaping -2.7
        &[("green_center", 10.0)],
        // deliver: goal_visible 0.1, holding 0; object_lost 1 of 2; shaping 0.9 * -3 + 3 = 0.3
        &[("block_in_pusher", 0.0)],
        // goal_visible 0; object_lost 2 of 2 fires before goal_lost (which also holds) -> centre; shaping 3
        &[("green_center", 0.0)],
    ];
    let (trace, rewards) = run_script(&mut bound, &mut world, script);
    assert_rewards(
        &rewards,
        &[
            0.4,
            0.4,
            1.5,
            0.0,
            0.1,
            0.0,
            0.0,
            0.4,
            0.4,
            1.5,
            0.1 + 2.0 - 2.7,
            0.1 + 1.0 + 3.0,
            0.1 + 2.0 - 2.7,
            0.1 + 0.3,
            3.0,
        ],
    );
    insta::assert_snapshot!("fallbacks", trace);
    let stats = bound.episode_stats();
    let rules: Vec<&str> = machine.rule_names().collect();
    let count = |name: &str| stats.rule_counts[rules.iter().position(|r| *r == name).unwrap()];
    assert_eq!(
        (
            count("object_lost"),
            count("goal_lost"),
            count("goal_seen"),
            count("centred")
        ),
        (2, 1, 2, 2)
    );
    assert_eq!(bound.phase_name(), "centre");
}

/// The time limit truncates in deliver: Phi(next) is kept (the learner bootstraps), unlike termination.
#[test]
fn truncation_keeps_the_potential() {
    let machine = seed002();
    let mut bound = machine.bind(&ENV_SIGNALS, GAMMA).unwrap();
    let mut world = World::new();
    bound.reset_with(&world.values).unwrap();
    let mut script: Vec<&[(&str, f64)]> = vec![
        &[("red_center", 40.0)],
        &[],
        &[("red_bottom", 1.0), ("block_in_pusher", 1.0)],
        &[("green_center", 10.0), ("target_distance", 2.0)],
    ];
    script.extend(std::iter::repeat_n(&[][..], 36));
    let (trace, rewards) = run_script(&mut bound, &mut world, &script);
    // In deliver every step pays goal_visible 0.1 + holding 0.1 + shaping 0.9 * -2 - (-2) = 0.2, including
    // the truncated 40th: Phi(next) stays -2.
    assert!((rewards[39] - 0.4).abs() < 1e-12, "{}", rewards[39]);
    assert!((rewards[38] - 0.4).abs() < 1e-12);
    insta::assert_snapshot!("truncation", trace);
    assert_eq!(
        bound.episode_stats().termination,
        Some((TerminalKind::Truncated, 1))
    );
}

/// Dwell: the guard must hold on consecutive steps; an interruption restarts the count.
#[test]
fn dwell_restarts_when_the_guard_fails() {
    let machine = seed002();
    let mut bound = machine.bind(&ENV_SIGNALS, GAMMA).unwrap();
    let mut world = World::new();
    bound.reset();
    let script: &[&[(&str, f64)]] = &[
        &[("red_center", 40.0)], // holds (1)
        &[("red_center", 20.0)], // fails (0)
        &[("red_center", 40.0)], // holds (1)
        &[("red_center", 45.0)], // holds (2) -> approach
    ];
    let (trace, rewards) = run_script(&mut bound, &mut world, script);
    assert_rewards(&rewards, &[0.4, 0.2, 0.4, 0.45]);
    insta::assert_snapshot!("dwell", trace);
    assert_eq!(bound.phase_name(), "approach");
}

/// Counterfactual evaluation from every phase matches the real step for the current phase, and gives
/// hand-computed rewards for the others.
#[test]
fn evaluate_from_every_phase() {
    let machine = seed002();
    let mut bound = machine.bind(&ENV_SIGNALS, GAMMA).unwrap();
    let mut world = World::new();
    world.set("target_distance", 2.0);
    bound.reset_with(&world.values).unwrap();
    world
        .set("red_center", 40.0)
        .set("block_in_pusher", 1.0)
        .set("red_bottom", 1.0)
        .set("green_center", 10.0)
        .set("target_distance", 1.0);
    let mut out = vec![Counterfactual::default(); 4];
    bound.evaluate_from_every_phase(&world.values, &mut out).unwrap();
    let real = bound.step(&world.values).unwrap().reward;
    assert_eq!(out[0].reward, real);
    assert_eq!(out[0].next_phase, 0); // dwell 2: not yet
    // approach: forward 0, closer 0.05 * 40 = 2.0; grabbed: 0.5 + 1.0
    assert_eq!((out[1].next_phase, out[1].reward), (2, 2.0 + 1.5));
    // carry: holding 0.1; goal_seen -> deliver +2.0; shaping 0.9 * -1.0 - 0
    assert!((out[2].reward - (0.1 + 2.0 - 0.9)).abs() < 1e-12);
    assert_eq!(out[2].next_phase, 3);
    // deliver: goal_visible 0.1 + holding 0.1; shaping 0.9 * -1 - (-2, deliver's Phi on the reset signals)
    assert!((out[3].reward - (0.2 + 1.1)).abs() < 1e-12, "{}", out[3].reward);
    assert_eq!(out[3].termination, None);
}

#[test]
fn phase_one_hot_and_transition_details() {
    let machine = seed002();
    let mut bound = machine.bind(&ENV_SIGNALS, GAMMA).unwrap();
    let mut one_hot = [9.0f32; 4];
    bound.phase_one_hot(&mut one_hot).unwrap();
    assert_eq!(one_hot, [1.0, 0.0, 0.0, 0.0]);
    assert!(bound.phase_one_hot(&mut [0.0; 3]).is_err());
    let mut world = World::new();
    world.set("red_center", 40.0);
    bound.step(&world.values).unwrap();
    let outcome = bound.step(&world.values).unwrap();
    let t = outcome.transition.unwrap();
    assert_eq!(
        (t.name, t.kind, t.from, t.to),
        ("centred", RuleKind::Transition, 0, 1)
    );
    bound.phase_one_hot(&mut one_hot).unwrap();
    assert_eq!(one_hot, [0.0, 1.0, 0.0, 0.0]);
    bound.reset();
    assert_eq!(
        (bound.phase(), bound.episode_step(), bound.episode_stats().steps),
        (0, 0, 0)
    );
}

#[test]
fn step_rejects_non_finite_signals_and_wrong_lengths() {
    let machine = seed002();
    let mut bound = machine.bind(&ENV_SIGNALS, GAMMA).unwrap();
    let mut world = World::new();
    world.set("green_bottom", f64::NAN);
    assert_eq!(
        bound.step(&world.values).unwrap_err().to_string(),
        "signal `green_bottom` is NaN, not a finite number"
    );
    world
        .set("green_bottom", 0.0)
        .set("target_distance", f64::NEG_INFINITY);
    assert_eq!(
        bound.step(&world.values).unwrap_err().to_string(),
        "signal `target_distance` is -inf, not a finite number"
    );
    // A signal the machine does not read may be anything.
    world.set("target_distance", 0.0).set("speed", f64::INFINITY);
    assert!(bound.step(&world.values).is_ok());
    assert_eq!(
        bound.step(&world.values[..3]).unwrap_err(),
        StepError::SignalCount {
            expected: 16,
            found: 3
        }
    );
    // Errors did not advance the machine.
    assert_eq!(bound.episode_step(), 1);
}

#[test]
fn bind_reports_missing_signals_and_bad_gamma() {
    let machine = seed002();
    let error = machine.bind(&["red_center", "speed"], 0.9).unwrap_err();
    assert_eq!(
        error.to_string(),
        "seed002.ron:7:9: signal \"red_left\": the environment does not provide this signal (it provides: red_center, speed)"
    );
    let error = machine.bind(&ENV_SIGNALS, 1.5).unwrap_err();
    assert_eq!(
        error.to_string(),
        "seed002.ron: bind: gamma must be in [0, 1], found 1.5"
    );
}

#[test]
fn bind_refuses_a_signal_name_listed_twice() {
    let machine = seed002();
    // "red_left" (read by the machine) at index 3 and again at index 16.
    let mut names = ENV_SIGNALS.to_vec();
    names.push("red_left");
    let error = machine.bind(&names, 0.9).unwrap_err();
    assert_eq!(error.kind(), reward_fsm::ErrorKind::DuplicateSignal);
    assert_eq!(error.context(), Some("signal \"red_left\""));
    assert_eq!((error.line(), error.column()), (None, None));
    assert_eq!(
        error.to_string(),
        "seed002.ron: signal \"red_left\": the environment lists this signal twice, at indices 3 and 16 of \
         the names given to bind (each name must appear once)"
    );
    // A name the machine does not read is refused too; the first repeated name is reported.
    let error = machine
        .bind(&["speed", "red_left", "step", "speed", "step"], 0.9)
        .unwrap_err();
    assert_eq!(
        error.to_string(),
        "seed002.ron: signal \"speed\": the environment lists this signal twice, at indices 0 and 3 of the \
         names given to bind (each name must appear once)"
    );
}
