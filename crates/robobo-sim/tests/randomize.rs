//! Domain randomization: each knob of a task's `randomize` changes the readings or the motion as it says,
//! and the defaults change nothing.

use std::path::PathBuf;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use robobo_sim::{Env, Randomization, Task};

fn load(name: &str) -> Task {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(format!("../../scenarios/tasks/{name}.ron"));
    Task::from_path(path).unwrap()
}

fn with(name: &str, randomize: Randomization) -> Task {
    let mut task = load(name);
    task.randomize = Some(randomize);
    task
}

/// Random actions from a seed, the same for every env they drive.
fn actions(n: usize, count: usize, seed: u64) -> Vec<usize> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..count).map(|_| rng.random_range(0..n)).collect()
}

/// What a step shows: the IR readings, the pose and the observation.
type Seen = ([f64; 8], (f64, f64, f64), Vec<f32>);

/// Steps `env` through `actions` from `seed`, recording what it shows after the reset and each step.
fn play(env: &mut Env, seed: u64, actions: &[usize]) -> Vec<Seen> {
    env.reset(seed);
    let mut out = vec![(env.ir(), env.robot_pose(), env.observation().to_vec())];
    for &a in actions {
        if env.step(a).unwrap().done() {
            break;
        }
        out.push((env.ir(), env.robot_pose(), env.observation().to_vec()));
    }
    out
}

#[test]
fn the_default_ranges_change_nothing_bit_for_bit() {
    for name in ["avoid", "collect", "push_home"] {
        let mut nominal = Env::new(&load(name)).unwrap();
        let mut neutral = Env::new(&with(name, Randomization::default())).unwrap();
        let steps = actions(nominal.num_actions(), 300, 1);
        assert_eq!(
            play(&mut nominal, 5, &steps),
            play(&mut neutral, 5, &steps),
            "{name}"
        );
    }
}

#[test]
fn an_ir_gain_of_two_doubles_every_reading_and_an_offset_adds_to_it() {
    let mut nominal = Env::new(&load("avoid")).unwrap();
    let steps = actions(nominal.num_actions(), 200, 2);
    let base = play(&mut nominal, 3, &steps);
    let mut doubled = Env::new(&with(
        "avoid",
        Randomization {
            ir_gain: (2.0, 2.0),
            ..Default::default()
        },
    ))
    .unwrap();
    let mut offset = Env::new(&with(
        "avoid",
        Randomization {
            ir_offset: (5.0, 5.0),
            ..Default::default()
        },
    ))
    .unwrap();
    let (doubled, offset) = (play(&mut doubled, 3, &steps), play(&mut offset, 3, &steps));
    let mut near = 0;
    for ((b, d), o) in base.iter().zip(&doubled).zip(&offset) {
        assert_eq!(b.1, d.1, "the motion does not depend on the readings");
        for i in 0..8 {
            assert_eq!(d.0[i], 2.0 * b.0[i]);
            assert_eq!(o.0[i], b.0[i] + 5.0);
        }
        near += usize::from(b.0.iter().any(|&r| r > 10.0));
    }
    assert!(near > 10, "the robot came near something in {near} steps only");
}

#[test]
fn a_latency_of_two_steps_delays_the_motion_by_two_control_steps() {
    let task = with(
        "avoid",
        Randomization {
            latency: (2, 2),
            ..Default::default()
        },
    );
    let mut late = Env::new(&task).unwrap();
    let mut nominal = Env::new(&load("avoid")).unwrap();
    let steps = actions(late.num_actions(), 60, 4);
    late.reset(7);
    nominal.reset(7);
    // The nominal robot stands still for two steps (a 0.3 s drive at 0, 0 is the action's duration),
    // then takes the same actions: its poses are the late robot's.
    nominal.drive(0.0, 0.0, 300.0).unwrap();
    nominal.drive(0.0, 0.0, 300.0).unwrap();
    let start = late.robot_pose();
    for (k, &a) in steps.iter().enumerate() {
        late.step(a).unwrap();
        if k < 2 {
            assert_eq!(late.robot_pose(), start, "step {k}: no command has arrived yet");
        } else {
            let spec = &task.actions[steps[k - 2]];
            nominal.drive(spec.left, spec.right, 300.0).unwrap();
            assert_eq!(late.robot_pose(), nominal.robot_pose(), "step {k}");
        }
        // The observation's wheel commands are the ones given, not the ones driving.
        assert_eq!(
            late.wheel_commands(),
            (task.actions[a].left, task.actions[a].right)
        );
    }
}

#[test]
fn the_motor_ratio_and_slip_scale_each_wheels_speed() {
    let randomize = Randomization {
        motor_ratio: (1.21, 1.21),
        wheel_slip: (0.1, 0.1),
        ..Default::default()
    };
    let task = with("avoid", randomize);
    let mut skewed = Env::new(&task).unwrap();
    let mut nominal = Env::new(&load("avoid")).unwrap();
    skewed.reset(1);
    nominal.reset(1);
    let (left, right) = (1.0 / 1.1 * 0.9, 1.1 * 0.9);
    for &a in &actions(skewed.num_actions(), 30, 5) {
        let spec = &task.actions[a];
        skewed.step(a).unwrap();
        nominal
            .drive(spec.left * left, spec.right * right, 300.0)
            .unwrap();
        let (s, n) = (skewed.robot_pose(), nominal.robot_pose());
        assert!(
            (s.0 - n.0).abs() < 1e-9 && (s.1 - n.1).abs() < 1e-9 && (s.2 - n.2).abs() < 1e-9,
            "{s:?} {n:?}"
        );
    }
    // Straight back, the faster right wheel turns the robot right (seen from above, backwards).
    let backwards = task.actions.iter().position(|a| a.left == a.right).unwrap();
    skewed.reset(1);
    let heading = skewed.robot_pose().2;
    skewed.step(backwards).unwrap();
    assert!(
        skewed.robot_pose().2 < heading - 0.01,
        "{} -> {}",
        heading,
        skewed.robot_pose().2
    );
}

#[test]
fn a_dead_sensor_keeps_its_first_reading_and_dropouts_repeat_the_previous_one() {
    let task = with(
        "avoid",
        Randomization {
            dead_sensor: 1.0,
            ..Default::default()
        },
    );
    let mut env = Env::new(&task).unwrap();
    let mut nominal = Env::new(&load("avoid")).unwrap();
    let steps = actions(env.num_actions(), 200, 6);
    let (trace, base) = (play(&mut env, 8, &steps), play(&mut nominal, 8, &steps));
    let dead = env
        .deviations()
        .unwrap()
        .dead_sensor
        .expect("a dead sensor with probability 1");
    assert!(trace.iter().all(|t| t.0[dead] == base[0].0[dead]));
    assert!(
        base.iter().any(|b| b.0[dead] != base[0].0[dead]),
        "the sensor would have changed"
    );
    for (t, b) in trace.iter().zip(&base) {
        for i in (0..8).filter(|&i| i != dead) {
            assert_eq!(t.0[i], b.0[i]);
        }
    }

    let task = with(
        "avoid",
        Randomization {
            ir_dropout: 0.5,
            ..Default::default()
        },
    );
    let mut env = Env::new(&task).unwrap();
    let trace = play(&mut env, 8, &steps);
    // Where the nominal reading differs from the last one seen, a dropped reading shows the last one.
    let (mut repeated, mut fresh) = (0, 0);
    for (k, (t, b)) in trace.iter().zip(&base).enumerate().skip(1) {
        for i in (0..8).filter(|&i| b.0[i] != trace[k - 1].0[i]) {
            if t.0[i] == b.0[i] {
                fresh += 1;
            } else {
                assert_eq!(
                    t.0[i],
                    trace[k - 1].0[i],
                    "step {k} sensor {i}: a dropped reading repeats the last"
                );
                repeated += 1;
            }
        }
    }
    let share = f64::from(repeated) / f64::from(repeated + fresh);
    assert!(
        repeated + fresh > 100 && (0.35..0.65).contains(&share),
        "{repeated} repeated, {fresh} fresh"
    );
}

#[test]
fn noise_and_a_different_ir_curve_change_the_readings_as_asked() {
    let steps = actions(3, 200, 9);
    let mut nominal = Env::new(&load("avoid")).unwrap();
    let base = play(&mut nominal, 2, &steps);
    let task = with(
        "avoid",
        Randomization {
            ir_noise: 0.5,
            ..Default::default()
        },
    );
    let noisy = play(&mut Env::new(&task).unwrap(), 2, &steps);
    let errors: Vec<f64> = noisy
        .iter()
        .zip(&base)
        .flat_map(|(n, b)| (0..8).map(move |i| n.0[i] - b.0[i]))
        .collect();
    let mean = errors.iter().sum::<f64>() / errors.len() as f64;
    let std = (errors.iter().map(|e| (e - mean).powi(2)).sum::<f64>() / errors.len() as f64).sqrt();
    // Readings are clamped at 0, so the empty ones (reading 0) only rise: the mean error is positive.
    assert!(
        mean > 0.0 && mean < 0.3 && (0.3..0.6).contains(&std),
        "mean {mean} std {std}"
    );
    assert_eq!(
        noisy,
        play(&mut Env::new(&task).unwrap(), 2, &steps),
        "the same seed, the same noise"
    );

    let curve = vec![(0.0, 0.0), (10.0, 40.0), (1000.0, 60.0)];
    let task = with(
        "avoid",
        Randomization {
            ir_curve: Some(curve),
            ..Default::default()
        },
    );
    let curved = play(&mut Env::new(&task).unwrap(), 2, &steps);
    for (c, b) in curved.iter().zip(&base) {
        for i in 0..8 {
            let x = b.0[i];
            let expected = if x <= 10.0 {
                4.0 * x
            } else {
                40.0 + 20.0 * (x.min(1000.0) - 10.0) / 990.0
            };
            assert!((c.0[i] - expected).abs() < 1e-9, "{} vs {expected}", c.0[i]);
        }
    }
}

#[test]
fn a_heavier_block_slides_otherwise_and_a_dark_camera_sees_no_colour() {
    // The robot's motion is imposed (it pushes whatever it meets), so the block's mass and friction show
    // in how the block slides and turns ahead of it.
    let pushed = |task: Task| {
        let mut env = Env::new(&task).unwrap();
        env.reset(3);
        // Facing the block, then straight ahead into it.
        let start = env.block_position().unwrap();
        let (x, y, _) = env.robot_pose();
        env.set_robot_pose(x, y, (start.1 - y).atan2(start.0 - x))
            .unwrap();
        let f = task
            .actions
            .iter()
            .position(|a| a.left == a.right && a.left > 0.0)
            .unwrap();
        for _ in 0..12 {
            if env.step(f).unwrap().done() {
                break;
            }
        }
        let end = env.block_position().unwrap();
        (
            end,
            ((end.0 - start.0).powi(2) + (end.1 - start.1).powi(2)).sqrt(),
        )
    };
    let (light_end, light) = pushed(load("push_home"));
    let heavy = Randomization {
        mass: (20.0, 20.0),
        friction: (3.0, 3.0),
        ..Default::default()
    };
    let (heavy_end, heavy) = pushed(with("push_home", heavy));
    let apart = ((light_end.0 - heavy_end.0).powi(2) + (light_end.1 - heavy_end.1).powi(2)).sqrt();
    assert!(
        light > 0.05 && heavy > 0.05 && apart > 0.005,
        "pushed {light} m and {heavy} m, {apart} m apart"
    );

    let mut nominal = Env::new(&load("collect")).unwrap();
    let mut dark = Env::new(&with(
        "collect",
        Randomization {
            brightness: (0.05, 0.05),
            ..Default::default()
        },
    ))
    .unwrap();
    let mut bright = Env::new(&with(
        "collect",
        Randomization {
            brightness: (1.0, 1.0),
            colour_jitter: 0.0,
            ..Default::default()
        },
    ))
    .unwrap();
    let (mut seen, mut equal) = (0, 0);
    for seed in 0..20 {
        nominal.reset(seed);
        dark.reset(seed);
        bright.reset(seed);
        let green: f64 = nominal.camera_features().green.iter().sum();
        seen += usize::from(green > 0.0);
        assert_eq!(
            dark.camera_features().green,
            [0.0; 3],
            "seed {seed}: every colour below the value floor"
        );
        assert!(dark.camera_bgr().iter().all(|&c| c <= 13), "seed {seed}");
        equal += usize::from(bright.camera_features() == nominal.camera_features());
    }
    assert!(seen > 5 && equal == 20, "{seen} frames with green, {equal} equal");
}

#[test]
fn a_bad_range_in_a_task_file_is_refused_at_its_position() {
    let text = std::fs::read_to_string(
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/tasks/avoid.ron"),
    )
    .unwrap();
    let at = text.rfind(')').unwrap();
    let bad = format!("{}    randomize: Some((ir_gain: (2.0, 0.5))),\n)", &text[..at]);
    let error = Task::from_ron_str(&bad, "avoid.ron").unwrap_err().to_string();
    let line = bad.lines().count() - 1;
    assert!(error.starts_with(&format!("avoid.ron:{line}:")), "{error}");
    assert!(
        error.contains("randomize.ir_gain") && error.contains("min <= max"),
        "{error}"
    );
    let unknown = format!("{}    randomize: Some((ir_gains: (1.0, 1.0))),\n)", &text[..at]);
    assert!(
        Task::from_ron_str(&unknown, "avoid.ron")
            .unwrap_err()
            .to_string()
            .contains("ir_gains")
    );
}
