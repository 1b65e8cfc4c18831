//! robobo-sim's integration tests, with hand-computed values.

use std::path::PathBuf;

use robobo_sim::{Env, ErrorKind, SIGNAL_NAMES, Task, check_env, ir_intensity, robobo, signal_index};

fn tasks_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/tasks")
}

fn load(name: &str) -> Task {
    Task::from_path(tasks_dir().join(format!("{name}.ron"))).unwrap()
}

fn sig(env: &Env, name: &str) -> f64 {
    env.signals()[signal_index(name).unwrap_or_else(|| panic!("no signal {name}"))]
}

/// A test scene: an empty 2 m arena, robot at the centre facing +x, noise off, one IR ray per sensor
/// with a 0.5 m range, and these actions: 0 = (100, 100), 1 = (-50, 50), 2 = (-100, -100),
/// 3 = (100, -100), 4 = (30, 30). `extra` replaces the obstacle/food/block/target/pusher lines.
fn scene(kind: &str, extra: &str) -> Task {
    let src = format!(
        r#"(
    name: "test",
    kind: {kind},
    arena: (size: 2.0, wall_height: 0.15),
    time_limit: 100000,
    layout: PerEpisode,
    start_heading: Degrees(0.0),
    {extra}
    ir: (range: 0.5, rays: 1, fan_deg: 0.0, noise: Off),
    camera: (width: 63, height: 48, hfov_deg: 60.0, pan_deg: 0.0, tilt_deg: -20.0, mount_height: 0.12),
    actions: [
        (name: "full", left: 100.0, right: 100.0),
        (name: "spin", left: -50.0, right: 50.0),
        (name: "back", left: -100.0, right: -100.0),
        (name: "spin_right", left: 100.0, right: -100.0),
        (name: "slow", left: 30.0, right: 30.0),
    ],
    observation: [Ir(Log1p(0.15)), Wheels(Linear(0.01)), GreenThirds(Linear(0.01)), RedBottom],
)"#
    );
    Task::from_ron_str(&src, "test.ron").unwrap_or_else(|e| panic!("{e}"))
}

fn empty() -> Task {
    scene("Avoid", "pusher: false,")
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
        if path.file_name().is_some_and(|n| n == "grasp.ron") {
            // Seed 000's grasp task has its own model and loader (src/grasp.rs), not an arena.
            robobo_sim::GraspTask::from_path(&path).unwrap();
            continue;
        }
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
fn observation_lengths_are_the_papers() {
    // avoid: 8 IR + 2 wheels; collect: + 3 green thirds; push_home: + red in the bottom third.
    // touch_any, touch_front: 8 IR + 2 wheels + 3 red thirds + red in the bottom third, 5 actions.
    for (name, len, actions) in [
        ("avoid", 10, 7),
        ("collect", 13, 7),
        ("push_home", 14, 3),
        ("touch_any", 14, 5),
        ("touch_front", 14, 5),
    ] {
        let env = Env::new(&load(name)).unwrap();
        assert_eq!(
            (env.observation_len(), env.num_actions()),
            (len, actions),
            "{name}"
        );
        assert_eq!(env.signal_names(), &SIGNAL_NAMES);
    }
    let env = Env::new(&load("avoid")).unwrap();
    assert_eq!(
        env.action_names(),
        [
            "forward_right",
            "forward_left",
            "left",
            "slight_left",
            "right",
            "right_right",
            "backwards"
        ]
    );
}

#[test]
fn full_speed_forward_moves_at_0_4_metres_per_second() {
    let mut env = Env::new(&empty()).unwrap();
    env.reset(1);
    env.step(0).unwrap();
    // 100 -> 0.40 m/s held for 0.3 s: 0.12 m along +x, no turn.
    assert!((sig(&env, "x") - 0.12).abs() < 1e-3, "x = {}", sig(&env, "x"));
    assert!(sig(&env, "y").abs() < 1e-4);
    assert!(sig(&env, "heading").abs() < 1e-4);
    assert!(
        (sig(&env, "speed") - 0.40).abs() < 4e-3,
        "speed = {}",
        sig(&env, "speed")
    );
    assert!((sig(&env, "displacement") - 0.12).abs() < 1e-3);
    // Backwards undoes it.
    env.step(2).unwrap();
    assert!(sig(&env, "x").abs() < 1e-3);
    assert!((sig(&env, "speed") + 0.40).abs() < 4e-3);
    assert!((sig(&env, "distance_travelled") - 0.24).abs() < 2e-3);
}

#[test]
fn opposite_wheels_turn_in_place() {
    let mut env = Env::new(&empty()).unwrap();
    env.reset(1);
    env.step(1).unwrap();
    // (-50, 50): each wheel 0.2 m/s, turn rate 0.4 / 0.1505 = 2.658 rad/s, 0.797 rad in 0.3 s.
    let expected = 0.4 / robobo::TRACK * 0.3;
    assert!(
        (sig(&env, "heading") - expected).abs() < 2e-3,
        "heading = {}",
        sig(&env, "heading")
    );
    assert!(sig(&env, "displacement") < 1e-3, "the axle midpoint stays put");
    assert!(sig(&env, "speed").abs() < 1e-2);
}

#[test]
fn ir_values_at_2_5_and_10_cm() {
    // 0.1288 * d^-1.7887 computed with Python: 2 cm 140.8846, 5 cm 27.3570, 10 cm 7.91801.
    assert!((ir_intensity(0.02) - 140.8846).abs() < 1e-3);
    assert!((ir_intensity(0.05) - 27.3570).abs() < 1e-3);
    assert!((ir_intensity(0.10) - 7.91801).abs() < 1e-4);
    // Clamped at 1 cm: 486.761.
    assert!((ir_intensity(0.0) - 486.761).abs() < 1e-2);
}

#[test]
fn front_ir_rises_toward_a_wall_and_matches_the_formula() {
    let mut env = Env::new(&empty()).unwrap();
    env.reset(1);
    let mut previous = sig(&env, "ir_front_c");
    assert_eq!(previous, 0.0, "the wall is 0.95 m away, out of the 0.5 m range");
    let mut checked = 0;
    for _ in 0..40 {
        env.step(4).unwrap(); // 30 % speed: 3.6 cm per step
        let reading = sig(&env, "ir_front_c");
        let x = sig(&env, "x");
        // FrontC sits 0.0537 m ahead of the axle; the wall's inner face is at x = 1.
        let d = 1.0 - (x + 0.0537);
        if d > 0.011 && d < 0.5 {
            let expected = 0.1288 * d.powf(-1.7887);
            assert!(
                (reading / expected - 1.0).abs() < 2e-3,
                "d = {d}: {reading} vs {expected}"
            );
            assert!(reading > previous, "the reading rises as the wall nears");
            assert_eq!(sig(&env, "collided"), 0.0, "d = {d}: not touching yet");
            checked += 1;
        }
        previous = reading;
        if sig(&env, "collided") > 0.0 {
            break;
        }
    }
    assert!(checked >= 10, "only {checked} readings in range");
    assert!(sig(&env, "collided") == 1.0, "the robot reached the wall");
    // Nothing behind: the back sensor sees the far wall 0.85 m+ away, beyond range.
    assert_eq!(sig(&env, "ir_back_c"), 0.0);
}

fn food_at(x: f64, y: f64) -> Task {
    scene(
        "Collect",
        &format!(
            "food: Some((count: 1, size: 0.06, height: 0.06, positions: Some([({x}, {y})]))), pusher: false,"
        ),
    )
}

#[test]
fn camera_sees_green_in_the_centre_third_with_food_ahead_and_none_behind() {
    let mut env = Env::new(&food_at(0.5, 0.0)).unwrap();
    env.reset(1);
    let (l, c, r) = (
        sig(&env, "green_left"),
        sig(&env, "green_center"),
        sig(&env, "green_right"),
    );
    assert!(c > 0.5, "centre third green {c}");
    assert_eq!((l, r), (0.0, 0.0));
    // 0.06 m at 0.5 m spans 6.9 degrees: about 7 of the 63 columns (21 per third).
    let image = env.camera_image();
    let green_columns = (0..63)
        .filter(|&col| (0..48).any(|row| image.material(col, row).is_green()))
        .count();
    assert!((6..=8).contains(&green_columns), "{green_columns} green columns");
    assert_eq!(sig(&env, "red_bottom"), 0.0);

    let mut behind = Env::new(&food_at(-0.5, 0.0)).unwrap();
    behind.reset(1);
    for name in ["green_left", "green_center", "green_right", "green_bottom"] {
        assert_eq!(sig(&behind, name), 0.0, "{name}");
    }
    // The observation carries the thirds at indices 10..13 (Linear(0.01)).
    assert!((f64::from(env.observation()[11]) - c * 0.01).abs() < 1e-6);
}

#[test]
fn touching_food_with_the_front_collects_it() {
    let mut env = Env::new(&food_at(0.4, 0.0)).unwrap();
    env.reset(1);
    assert_eq!(sig(&env, "food_remaining"), 1.0);
    assert!((sig(&env, "food_distance") - 0.4).abs() < 1e-6);
    let mut steps = 0;
    loop {
        let r = env.step(0).unwrap();
        steps += 1;
        if r.terminated {
            break;
        }
        assert!(steps < 10);
    }
    // The front zone reaches 0.063 m ahead of the axle, the food's near face is at 0.37 m:
    // collected during the third 0.12 m step.
    assert_eq!(steps, 3);
    assert_eq!(sig(&env, "food_collected"), 1.0);
    assert_eq!(sig(&env, "food_total"), 1.0);
    assert_eq!(sig(&env, "food_remaining"), 0.0);
    assert_eq!(sig(&env, "food_distance"), 2.0 * 2f64.sqrt());
    assert_eq!(env.episode_metrics().primary, 1.0);
}

fn push_scene(block_distance: f64, target_distance: (f64, f64)) -> Task {
    scene(
        "PushHome",
        &format!(
            "block: Some((size: 0.06, height: 0.08, mass: 0.2, friction: 0.4, floor_damping: 4.0, \
             distance: ({block_distance}, {block_distance}), bearing_deg: 0.0)), \
             target: Some((size: 0.3, distance_from_block: ({}, {}), bearing_deg: 0.0)), pusher: true,",
            target_distance.0, target_distance.1
        ),
    )
}

#[test]
fn a_pushed_block_moves_and_stays_in_the_pusher() {
    // No target: an Avoid scene with the block and the pusher, so nothing ends the episode.
    let task = scene(
        "Avoid",
        "block: Some((size: 0.06, height: 0.08, mass: 0.2, friction: 0.4, floor_damping: 4.0, \
         distance: (0.3, 0.3), bearing_deg: 0.0)), pusher: true,",
    );
    let mut env = Env::new(&task).unwrap();
    env.reset(1);
    let start = sig(&env, "block_distance");
    assert_eq!(sig(&env, "block_in_pusher"), 0.0);
    assert!(
        sig(&env, "block_bearing").abs() < 0.31,
        "the block is seeded within +-0.3 rad of ahead"
    );
    for _ in 0..4 {
        env.step(4).unwrap();
    }
    for _ in 0..5 {
        env.step(4).unwrap();
    }
    // 9 steps at 0.12 m/s * 0.3 s = 0.324 m: the robot (front of the fork 0.113 m ahead) has reached the
    // block, which started 0.27 m from the fork's mouth at x = 0.3.
    assert_eq!(sig(&env, "block_in_pusher"), 1.0);
    assert!(
        sig(&env, "red_bottom") == 1.0,
        "the block in the fork is in the bottom third of the image"
    );
    let robot_x = sig(&env, "x");
    for _ in 0..10 {
        env.step(4).unwrap();
    }
    let pushed = sig(&env, "x") - robot_x;
    assert!(
        (pushed - 0.36).abs() < 0.02,
        "robot advanced {pushed} m while pushing"
    );
    assert_eq!(sig(&env, "block_in_pusher"), 1.0, "the fork keeps the block");
    assert!(
        sig(&env, "block_distance") < start,
        "block distance is measured to the axle"
    );
    assert_eq!(sig(&env, "collided"), 0.0, "a block is not an obstacle");
}

#[test]
fn the_pusher_keeps_the_block_through_push_homes_gentle_curves() {
    let task = load("push_home");
    let (left, right) = (1, 2); // (10, 40) and (40, 10)
    let mut kept = 0;
    let mut tried = 0;
    for seed in 0..10 {
        let mut env = Env::new(&task).unwrap();
        env.reset(seed);
        // Steer at the block until it is in the fork.
        let mut steps = 0;
        while sig(&env, "block_in_pusher") == 0.0 && steps < 40 {
            let b = sig(&env, "block_bearing");
            let action = if b > 0.1 {
                left
            } else if b < -0.1 {
                right
            } else {
                0
            };
            if env.step(action).unwrap().done() {
                break;
            }
            steps += 1;
        }
        if sig(&env, "block_in_pusher") == 0.0 || env.is_done() {
            continue;
        }
        tried += 1;
        // Four curves one way, four the other: 8 * 13.7 degrees of turning.
        let mut held = true;
        for action in [left, left, left, left, right, right, right, right] {
            if env.step(action).unwrap().done() {
                break;
            }
            held &= sig(&env, "block_in_pusher") == 1.0;
        }
        kept += usize::from(held);
    }
    assert!(tried >= 8, "reached the block in {tried} of 10 episodes");
    assert_eq!(kept, tried, "the fork lost the block while curving");
}

#[test]
fn a_block_inside_the_target_is_delivered() {
    // Target centred on the block: delivered from the start, so the first step terminates.
    let mut env = Env::new(&push_scene(0.4, (0.0, 0.0))).unwrap();
    env.reset(2);
    assert_eq!(sig(&env, "delivered"), 1.0);
    assert!(sig(&env, "block_target_distance") < 1e-6);
    assert!(env.step(4).unwrap().terminated);
    assert_eq!(env.episode_metrics().steps_to_deliver, Some(1));

    // Block 0.3 m ahead, the 0.3 m target 0.4 m beyond it: pushing straight delivers it once the block
    // centre crosses x = 0.3 + 0.4 - 0.15 = 0.55.
    let mut env = Env::new(&push_scene(0.3, (0.4, 0.4))).unwrap();
    env.reset(1);
    assert_eq!(sig(&env, "delivered"), 0.0);
    let mut result = env.step(0).unwrap();
    while !result.done() {
        if sig(&env, "step") == 4.0 {
            let x = sig(&env, "x");
            assert!(x > 0.455 && x < 0.47, "x = {x}");
        }
        result = env.step(0).unwrap();
        assert!(sig(&env, "step") < 30.0);
    }
    assert!(result.terminated && !result.truncated);
    let m = env.episode_metrics();
    assert!(m.delivered && m.primary == 1.0);
    // The body's front (0.053 m ahead of the axle, between the prongs) reaches the block's near face
    // (0.27 m) after 0.217 m; the block centre then has 0.25 m to go: 0.467 m in all. Four free steps
    // would cover 0.48 m, but the impact shares the 0.6 kg robot's momentum with the 0.2 kg block
    // (0.4 -> 0.3 m/s for a physics step), costing about 1.6 cm: x = 0.464 after step 4, so step 5
    // delivers.
    assert_eq!(m.steps_to_deliver, Some(5));
    assert!(env.step(0).is_err(), "stepping a finished episode is an error");
}

#[test]
fn no_tunnelling_through_walls_at_full_speed_over_100000_steps() {
    let task = load("avoid");
    let mut task = task;
    for (a, (l, r)) in task.actions.iter_mut().zip(
        [(100.0, 100.0), (100.0, 90.0), (90.0, 100.0), (-100.0, -100.0)]
            .iter()
            .cycle(),
    ) {
        a.left = *l;
        a.right = *r;
    }
    task.time_limit = 2000;
    let mut env = Env::new(&task).unwrap();
    env.reset(5);
    let half = task.arena_size / 2.0;
    let mut state = 12345u64;
    let mut collisions = 0u64;
    let mut deepest = 0.0f64;
    for step in 0..100_000u64 {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        // Mostly full speed ahead, sometimes a curve or a reverse.
        let action = match (state >> 33) % 10 {
            0..=5 => 0,
            6 => 1,
            7 => 2,
            8 => 3,
            _ => 4 + (state >> 40) as usize % 3,
        };
        let r = env.step(action).unwrap();
        let (x, y, h) = (sig(&env, "x"), sig(&env, "y"), sig(&env, "heading"));
        // Every corner of the body stays inside the walls, up to the contact solver's 1 mm allowed
        // error (0.33 mm measured at worst over this run, below).
        for (fx, fy) in [(0.053, 0.058), (0.053, -0.058), (-0.146, 0.058), (-0.146, -0.058)] {
            let cx = x + fx * h.cos() - fy * h.sin();
            let cy = y + fx * h.sin() + fy * h.cos();
            deepest = deepest.max(cx.abs() - half).max(cy.abs() - half);
            assert!(
                cx.abs() < half + 0.001 && cy.abs() < half + 0.001,
                "step {step}: corner at ({cx}, {cy}), {:.2} mm into the wall",
                (cx.abs().max(cy.abs()) - half) * 1000.0
            );
        }
        assert!(env.signals().iter().all(|v| v.is_finite()), "step {step}: NaN");
        assert!(
            env.observation().iter().all(|v| v.is_finite()),
            "step {step}: NaN"
        );
        collisions += sig(&env, "collided") as u64;
        if r.done() {
            env.reset(step);
        }
    }
    assert!(
        collisions > 1000,
        "the robot hit walls and obstacles ({collisions} steps)"
    );
    // The contact solver may let a corner sink up to its 1 mm allowed error into the 0.2 m thick wall
    // (0.33 mm at worst over this run); with rapier's default contact recycling (points kept until the
    // bodies drift 5 cm) it was 9 mm.
    eprintln!("deepest wall penetration {:.2} mm", deepest * 1000.0);
}

/// How many leading signals the golden digests of avoid, collect and push_home hash; the signals after
/// them (seed 001's contact and wall signals) are covered by the touch digests.
const PINNED_SIGNALS: usize = 40;

/// How many leading signals the touch tasks' digests (and the pixel tasks') hash; the coverage signals
/// after them (`cells_visited`, `new_cells`) are covered by the explore digest.
const TOUCH_PINNED_SIGNALS: usize = 44;

/// FNV-1a over the bits of every observation and of the first `signals` signals of a seeded run.
fn trajectory_digest(task: &Task, seed: u64, steps: usize) -> u64 {
    trajectory_digest_of(task, seed, steps, PINNED_SIGNALS)
}

fn trajectory_digest_of(task: &Task, seed: u64, steps: usize, signals: usize) -> u64 {
    let mut env = Env::new(task).unwrap();
    let mut hash = 0xcbf29ce484222325u64;
    let mut eat = |bytes: &[u8]| {
        for &b in bytes {
            hash ^= u64::from(b);
            hash = hash.wrapping_mul(0x100000001b3);
        }
    };
    env.reset(seed);
    let mut episode = 0;
    for step in 0..steps {
        let action = (step * 7 + step / 5) % env.num_actions();
        let r = env.step(action).unwrap();
        for v in env.observation() {
            eat(&v.to_bits().to_le_bytes());
        }
        for v in &env.signals()[..signals] {
            eat(&v.to_bits().to_le_bytes());
        }
        if r.done() {
            episode += 1;
            env.reset(seed + episode);
        }
    }
    hash
}

/// Golden digests of 600 seeded steps per task (seed 42, actions `(7 step + step / 5) mod n`).
///
/// A mismatch means the simulation no longer produces the same trajectory bit for bit: a change to
/// the physics (rapier version or parameters), the layout draw, the sensors, the signal table or the
/// task files. If the change is intended, say so in the commit and update the constant; if not, it is
/// a determinism or portability bug.
const GOLDEN: [(&str, u64); 3] = [
    ("avoid", 0x8d7e989ab9900a8b),
    ("collect", 0x5df4c2ebf435872e),
    ("push_home", 0x25a4953cbd130035),
];

#[test]
fn seeded_trajectories_match_the_golden_digests() {
    let mut digests = Vec::new();
    for (name, _) in GOLDEN {
        let task = load(name);
        let digest = trajectory_digest(&task, 42, 600);
        assert_eq!(
            digest,
            trajectory_digest(&task, 42, 600),
            "{name}: same seed, different run"
        );
        assert_ne!(
            digest,
            trajectory_digest(&task, 43, 600),
            "{name}: the seed changes nothing"
        );
        digests.push((name, digest));
    }
    let shown: Vec<String> = digests
        .iter()
        .map(|(n, d)| format!("(\"{n}\", {d:#018x})"))
        .collect();
    assert_eq!(digests, GOLDEN, "digests now: [{}]", shown.join(", "));
}

#[test]
fn unknown_fields_and_bad_values_name_file_line_column_and_field() {
    let src = std::fs::read_to_string(tasks_dir().join("avoid.ron")).unwrap();
    let bad = src.replace("time_limit: 200,", "time_limit: 200,\n    time_limt: 3,");
    let err = Task::from_ron_str(&bad, "avoid.ron").unwrap_err();
    let message = err.to_string();
    assert!(matches!(err.kind(), ErrorKind::Parse { .. }));
    assert!(message.starts_with("avoid.ron:"), "{message}");
    assert!(message.contains("time_limt"), "{message}");
    let line = src.lines().position(|l| l.contains("time_limit: 200")).unwrap() + 2;
    assert!(message.starts_with(&format!("avoid.ron:{line}:")), "{message}");

    let bad = src.replace("width: 64", "width: 0");
    let err = Task::from_ron_str(&bad, "avoid.ron").unwrap_err();
    let line = src.lines().position(|l| l.contains("width: 64")).unwrap() + 1;
    let col = src.lines().nth(line - 1).unwrap().find("width").unwrap() + 1;
    assert_eq!(
        err.to_string(),
        format!("avoid.ron:{line}:{col}: field `camera.width`: must be in 3..=512 (got 0)")
    );
    assert!(Env::new(&load("avoid")).unwrap().step(7).is_err());
}

#[test]
fn top_down_and_camera_pictures_show_the_scene() {
    let mut env = Env::new(&food_at(0.5, 0.0)).unwrap();
    env.reset(1);
    // 400 px over 2.08 m (2 m arena + 4 cm of wall each side): 192.3 px/m, the centre at (200, 200).
    let top = robobo_sim::render_top_down(&env, 400);
    assert_eq!(top.dimensions(), (400, 400));
    // The food's centre (0.5, 0) is at pixel (296, 200); the robot body's centre (-0.0465, 0) at (191, 200).
    assert_eq!(top.get_pixel(296, 200).0, robobo_sim::Material::Food.rgb());
    assert_eq!(top.get_pixel(191, 200).0, [235, 235, 235]);
    assert_eq!(top.get_pixel(2, 2).0, robobo_sim::Material::Wall.rgb());

    let camera = robobo_sim::render_camera(&env, 4);
    assert_eq!(camera.dimensions(), (63 * 4, 48 * 4));
    let green = camera
        .pixels()
        .filter(|p| p.0[1] > p.0[0] + 60 && p.0[1] > p.0[2] + 60)
        .count();
    // Every green camera pixel (the food) becomes 16 image pixels.
    let image = env.camera_image();
    let seen = (0..63)
        .flat_map(|c| (0..48).map(move |r| (c, r)))
        .filter(|&(c, r)| image.material(c, r).is_green())
        .count();
    assert!(seen > 0);
    assert_eq!(green, 16 * seen);

    let dir = std::env::temp_dir().join(format!("robobo-sim-render-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    robobo_sim::save_png(&top, dir.join("top.png")).unwrap();
    let mut gif = robobo_sim::GifRecorder::new(200, 100);
    gif.record(&env);
    env.step(0).unwrap();
    gif.record(&env);
    assert_eq!(gif.frames().len(), 2);
    gif.save(dir.join("ep.gif")).unwrap();
    let bytes = std::fs::read(dir.join("ep.gif")).unwrap();
    assert_eq!(&bytes[..6], b"GIF89a");
    let png = std::fs::read(dir.join("top.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_vector_of_envs_steps_like_single_envs() {
    let task = load("collect");
    let mut batch = robobo_sim::VecEnv::new(&task, 3).unwrap();
    let mut singles: Vec<Env> = (0..3).map(|_| Env::new(&task).unwrap()).collect();
    let seeds = [5, 6, 7];
    batch.reset(&seeds).unwrap();
    for (env, &seed) in singles.iter_mut().zip(&seeds) {
        env.reset(seed);
    }
    for step in 0..50 {
        let actions = [step % 7, (step * 3) % 7, (step * 5 + 1) % 7];
        let results = batch.step(&actions).unwrap().to_vec();
        for (i, env) in singles.iter_mut().enumerate() {
            assert_eq!(env.step(actions[i]).unwrap(), results[i]);
            assert_eq!(env.observation(), &batch.observations()[i * 13..(i + 1) * 13]);
            assert_eq!(env.signals(), batch.envs()[i].signals());
        }
    }
    let err = batch.step(&[0, 0]).unwrap_err();
    assert_eq!(err.to_string(), "2 values given for 3 environments");
    singles[1].reset(9);
    assert_eq!(batch.reset_one(1, 9).unwrap(), singles[1].observation());
    assert_eq!(&batch.observations()[13..26], singles[1].observation());
    assert_eq!(
        batch.reset_one(3, 0).unwrap_err().to_string(),
        "no environment 3: there are 3 (0..3)"
    );
}

#[test]
fn observation_is_the_normalised_signals() {
    // avoid: Ir(Log1p(0.15)), Wheels(Linear(0.01)).
    let mut env = Env::new(&load("avoid")).unwrap();
    env.reset(4);
    for step in 0..60 {
        env.step((step * 3) % 7).unwrap();
        let obs = env.observation();
        for (i, (&o, &ir)) in obs[..8].iter().zip(&env.signals()[..8]).enumerate() {
            assert_eq!(o, (ir.ln_1p() * 0.15) as f32, "IR {i}");
        }
        assert_eq!(obs[8], (sig(&env, "wheel_left") * 0.01) as f32);
        assert_eq!(obs[9], (sig(&env, "wheel_right") * 0.01) as f32);
    }
}

#[test]
fn ir_noise_is_seeded_multiplicative_and_saturates() {
    // The robot faces a wall 5 cm ahead of FrontC after driving; with 5 % noise the readings scatter
    // around the noise-free value, identically for the same seed.
    let quiet = empty();
    let noisy_src = |std: f64| {
        let mut t = quiet.clone();
        t.ir.noise = robobo_sim::IrNoise::Multiplicative { std };
        t
    };
    let run = |task: &Task, seed: u64| {
        let mut env = Env::new(task).unwrap();
        env.reset(seed);
        // 0.947 m to the wall contact; 7 full steps = 0.84 m leave FrontC at 1 - 0.8937 = 0.106 m.
        for _ in 0..7 {
            env.step(0).unwrap();
        }
        sig(&env, "ir_front_c")
    };
    let exact = run(&quiet, 1);
    assert!(
        (exact - 0.1288 * (1.0f64 - 0.84 - 0.0537).powf(-1.7887)).abs() / exact < 0.01,
        "{exact}"
    );
    let noisy = noisy_src(0.05);
    let samples: Vec<f64> = (0..200).map(|seed| run(&noisy, seed)).collect();
    assert_eq!(run(&noisy, 3), samples[3], "same seed, same noise");
    let mean = samples.iter().sum::<f64>() / samples.len() as f64;
    let sd = (samples.iter().map(|v| (v / exact - 1.0).powi(2)).sum::<f64>() / samples.len() as f64).sqrt();
    // Mean within 3 standard errors (0.05 / sqrt(200) = 0.0035) of the exact value; spread about 5 %.
    assert!((mean / exact - 1.0).abs() < 0.011, "mean {mean} vs {exact}");
    assert!((sd - 0.05).abs() < 0.01, "relative spread {sd}");
}

#[test]
fn a_fixed_layout_keeps_obstacles_and_food_across_seeds() {
    let src = std::fs::read_to_string(tasks_dir().join("collect.ron")).unwrap();
    let fixed = Task::from_ron_str(
        &src.replace("layout: PerEpisode", "layout: Fixed(9)"),
        "collect.ron",
    )
    .unwrap();
    let mut env = Env::new(&fixed).unwrap();
    let picture = |env: &Env| robobo_sim::render_top_down(env, 100);
    env.reset(1);
    let heading_1 = sig(&env, "heading");
    let food_1 = picture(&env)
        .pixels()
        .filter(|p| p.0 == robobo_sim::Material::Food.rgb())
        .count();
    env.reset(2);
    assert_ne!(
        heading_1,
        sig(&env, "heading"),
        "the start heading still follows the episode seed"
    );
    let food_2 = picture(&env)
        .pixels()
        .filter(|p| p.0 == robobo_sim::Material::Food.rgb())
        .count();
    assert!(food_1 > 0 && food_1 == food_2);
    // Same food, so the same distances to the nearest one from the same start point.
    let mut again = Env::new(&fixed).unwrap();
    again.reset(1);
    assert_eq!(sig(&again, "food_distance"), {
        env.reset(1);
        sig(&env, "food_distance")
    });
}

#[test]
fn inconsistent_tasks_are_rejected_naming_the_field() {
    let src = std::fs::read_to_string(tasks_dir().join("push_home.ron")).unwrap();
    let start = src.find("    target: Some(").unwrap();
    let end = start + src[start..].find('\n').unwrap() + 1;
    let no_target = format!("{}    target: None,\n{}", &src[..start], &src[end..]);
    let err = Task::from_ron_str(&no_target, "push_home.ron").unwrap_err();
    assert!(
        err.to_string()
            .ends_with("field `target`: a PushHome task needs a `block` and a `target`"),
        "{err}"
    );
    let bad_duration = src.replace("action_duration: 0.3", "action_duration: 0.33");
    let err = Task::from_ron_str(&bad_duration, "push_home.ron").unwrap_err();
    assert!(
        err.to_string()
            .contains("field `physics.action_duration`: must be a whole number"),
        "{err}"
    );
    let dup = src.replace("(name: \"right\"", "(name: \"left\"");
    let err = Task::from_ron_str(&dup, "push_home.ron").unwrap_err();
    assert!(
        err.to_string()
            .contains("field `actions[2].name`: duplicate action name \"left\""),
        "{err}"
    );
}

/// A touch scene: the block (6 cm, turned by up to +-0.3 rad) 0.3 m dead ahead of the robot, which
/// carries the pusher (prong tips 0.113 m ahead of the axle).
fn touch_scene(kind: &str) -> Task {
    scene(
        kind,
        "block: Some((size: 0.06, height: 0.08, mass: 0.2, friction: 0.4, floor_damping: 4.0, \
         distance: (0.3, 0.3), bearing_deg: 0.0)), pusher: true,",
    )
}

fn touch_signals(env: &Env) -> [f64; 4] {
    ["contact", "contact_front", "contact_other", "wall_hit"].map(|n| sig(env, n))
}

#[test]
fn the_touch_signals_are_appended_after_the_original_table() {
    assert_eq!(SIGNAL_NAMES.len(), 46);
    assert_eq!(SIGNAL_NAMES[44..], ["cells_visited", "new_cells"]);
    assert_eq!(SIGNAL_NAMES[39], "step");
    assert_eq!(
        SIGNAL_NAMES[40..44],
        ["contact", "contact_front", "contact_other", "wall_hit"]
    );
}

#[test]
fn driving_straight_at_the_block_touches_it_with_the_front_on_the_second_step() {
    // The block's near face is 0.3 - 0.03 to 0.3 - 0.0375 m ahead (its turn is within +-0.3 rad). The
    // 6 cm block fits the 9 cm mouth, so the body's front face (0.053 m) meets it first: a gap of
    // 0.210-0.217 m. Full speed moves 0.12 m a step: no contact after the first step, contact during
    // the second.
    for kind in ["TouchAny", "TouchFront"] {
        let mut env = Env::new(&touch_scene(kind)).unwrap();
        for seed in 0..5 {
            env.reset(seed);
            assert_eq!(touch_signals(&env), [0.0; 4]);
            let first = env.step(0).unwrap();
            assert!(!first.done(), "{kind} seed {seed}");
            assert_eq!(touch_signals(&env), [0.0; 4]);
            let second = env.step(0).unwrap();
            assert!(second.terminated && !second.truncated, "{kind} seed {seed}");
            assert_eq!(touch_signals(&env), [1.0, 1.0, 0.0, 0.0], "{kind} seed {seed}");
            assert_eq!(env.episode_metrics().primary, 1.0, "{kind} seed {seed}");
            assert!(env.step(0).is_err(), "the episode is over");
        }
    }
}

/// Four spins of (-50, 50) turn the robot in place by 4 x 0.797 rad = 182.7 degrees: its back then faces
/// the block.
fn turn_around(env: &mut Env) {
    for _ in 0..4 {
        assert!(!env.step(1).unwrap().done());
        assert_eq!(touch_signals(env), [0.0; 4]);
    }
}

#[test]
fn backing_into_the_block_is_another_contact_a_success_only_for_touch_any() {
    // After turning round, the back (0.146 m behind the axle) is 0.117-0.124 m from the block's near
    // face; backing at 0.12 m a step touches it in the first or second step.
    for (kind, success) in [("TouchAny", 1.0), ("TouchFront", 0.0)] {
        let mut env = Env::new(&touch_scene(kind)).unwrap();
        for seed in 0..5 {
            env.reset(seed);
            turn_around(&mut env);
            let mut steps = 0;
            let end = loop {
                steps += 1;
                let r = env.step(2).unwrap();
                if r.done() || steps == 3 {
                    break r;
                }
            };
            assert!(end.terminated && steps <= 2, "{kind} seed {seed}: {steps} steps");
            assert_eq!(touch_signals(&env), [1.0, 0.0, 1.0, 0.0], "{kind} seed {seed}");
            assert_eq!(env.episode_metrics().primary, success, "{kind} seed {seed}");
        }
    }
}

#[test]
fn driving_into_a_wall_ends_a_touch_episode_as_a_failure() {
    // Turned round (heading 182.7 degrees), the prong tips' far corner is 0.1155 m from the axle along
    // -x; the wall's face is at -1.0 m, touched within 2 mm: 0.8825 m at 0.1199 m a step = 7.36 steps,
    // so the eighth forward step touches it.
    let mut env = Env::new(&touch_scene("TouchAny")).unwrap();
    env.reset(0);
    turn_around(&mut env);
    for step in 1..=7 {
        assert!(!env.step(0).unwrap().done(), "step {step}");
        assert_eq!(touch_signals(&env), [0.0; 4]);
    }
    let hit = env.step(0).unwrap();
    assert!(hit.terminated && !hit.truncated);
    assert_eq!(touch_signals(&env), [0.0, 0.0, 0.0, 1.0]);
    assert_eq!(sig(&env, "collided"), 1.0);
    assert_eq!(env.episode_metrics().primary, 0.0);
}

#[test]
fn a_touch_episode_is_truncated_after_the_time_limit() {
    let task = Task {
        time_limit: 5,
        ..touch_scene("TouchAny")
    };
    let mut env = Env::new(&task).unwrap();
    env.reset(1);
    // Spinning in place never reaches the block (the back corners sweep 0.157 m, the block is 0.26 m away).
    for step in 1..=4 {
        assert!(!env.step(1).unwrap().done(), "step {step}");
    }
    let last = env.step(1).unwrap();
    assert!(last.truncated && !last.terminated);
    assert_eq!(env.episode_metrics().primary, 0.0);
}

#[test]
fn the_touch_tasks_keep_their_golden_digests_over_their_44_signals() {
    // Pinned like the others, over the 44 signals of the table when they were pinned (the coverage
    // signals appended since are covered by the explore digest). The two tasks differ only in which contact is a
    // success (a metric, not a signal), so the same seeded actions give the same trajectory.
    const GOLDEN_TOUCH: [(&str, u64); 2] = [
        ("touch_any", 0x9e902ae1a5da1570),
        ("touch_front", 0x9e902ae1a5da1570),
    ];
    let digests: Vec<(&str, u64)> = GOLDEN_TOUCH
        .iter()
        .map(|&(name, _)| {
            (
                name,
                trajectory_digest_of(&load(name), 42, 600, TOUCH_PINNED_SIGNALS),
            )
        })
        .collect();
    let shown: Vec<String> = digests
        .iter()
        .map(|(n, d)| format!("(\"{n}\", {d:#018x})"))
        .collect();
    assert_eq!(digests, GOLDEN_TOUCH, "digests now: [{}]", shown.join(", "));
}

/// FNV-1a over the grasp model's states, step seconds and signals over `steps` seeded steps (actions
/// `(7 step + step / 5) mod n`, a new seeded attempt after each that ends).
fn grasp_digest(seed: u64, steps: usize) -> u64 {
    let task = robobo_sim::GraspTask::from_path(tasks_dir().join("grasp.ron")).unwrap();
    let mut env = robobo_sim::GraspEnv::new(&task);
    let mut hash = 0xcbf29ce484222325u64;
    let mut eat = |bytes: &[u8]| {
        for &b in bytes {
            hash ^= u64::from(b);
            hash = hash.wrapping_mul(0x100000001b3);
        }
    };
    eat(&(env.reset(seed) as u64).to_le_bytes());
    let mut attempt = 0;
    for step in 0..steps {
        let r = env.step((step * 7 + step / 5) % task.num_actions()).unwrap();
        eat(&(r.state as u64).to_le_bytes());
        eat(&r.seconds.to_bits().to_le_bytes());
        for v in env.signals() {
            eat(&v.to_bits().to_le_bytes());
        }
        if r.terminated {
            attempt += 1;
            eat(&(env.reset(seed + attempt) as u64).to_le_bytes());
        }
    }
    hash
}

#[test]
fn the_pixel_tasks_and_the_grasp_model_keep_their_golden_digests() {
    // Like the others: 600 seeded steps, seed 42, over the whole signal table and, for the pixel tasks,
    // every grayscale frame of the stacked observation. A mismatch means what GOLDEN's doc says. The two
    // pixel tasks share a digest for the reason the touch tasks do (they differ only in a metric).
    const GOLDEN_PIXELS: [(&str, u64); 2] = [
        ("touch_any_pixels", 0x401fa5ece49e1caa),
        ("touch_front_pixels", 0x401fa5ece49e1caa),
    ];
    const GOLDEN_GRASP: u64 = 0xf90b335c276ee83b;
    let mut digests: Vec<(&str, u64)> = GOLDEN_PIXELS
        .iter()
        .map(|&(name, _)| {
            let task = load(name);
            assert!(task.pixel_shape().is_some(), "{name} observes pixels");
            let digest = trajectory_digest_of(&task, 42, 600, TOUCH_PINNED_SIGNALS);
            assert_ne!(
                digest,
                trajectory_digest_of(&task, 43, 600, TOUCH_PINNED_SIGNALS),
                "{name}: the seed changes nothing"
            );
            (name, digest)
        })
        .collect();
    let grasp = grasp_digest(42, 600);
    assert_eq!(grasp, grasp_digest(42, 600), "grasp: same seed, different run");
    assert_ne!(grasp, grasp_digest(43, 600), "grasp: the seed changes nothing");
    digests.push(("grasp", grasp));
    let shown: Vec<String> = digests
        .iter()
        .map(|(n, d)| format!("(\"{n}\", {d:#018x})"))
        .collect();
    let mut golden = GOLDEN_PIXELS.to_vec();
    golden.push(("grasp", GOLDEN_GRASP));
    assert_eq!(digests, golden, "digests now: [{}]", shown.join(", "));
}

/// The grayscale of a saved camera PNG, row by row from the top.
fn saved_grayscale(env: &Env, path: &std::path::Path) -> Vec<f32> {
    robobo_sim::save_png(&robobo_sim::render_camera(env, 1), path).unwrap();
    let image = image::open(path).unwrap().to_rgb8();
    image
        .pixels()
        .map(|p| (0.299 * f32::from(p[0]) + 0.587 * f32::from(p[1]) + 0.114 * f32::from(p[2])) / 255.0)
        .collect()
}

#[test]
fn the_pixel_observation_is_the_saved_camera_image_in_grayscale_stacked_oldest_first() {
    let task = load("touch_any_pixels");
    assert_eq!(task.pixel_shape(), Some((4, 64, 64)));
    let mut env = Env::new(&task).unwrap();
    assert_eq!(env.observation_len(), 4 * 64 * 64);
    let dir = std::env::temp_dir().join(format!("robobo-sim-pixels-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    env.reset(3);
    let mut images = vec![saved_grayscale(&env, &dir.join("0.png"))];
    let frame = 64 * 64;
    // After a reset every frame is the first image.
    for k in 0..4 {
        assert_eq!(
            &env.observation()[k * frame..(k + 1) * frame],
            &images[0][..],
            "frame {k}"
        );
    }
    // The block is in view, so the image is not blank.
    assert!(images[0].iter().any(|&v| (v - images[0][0]).abs() > 0.05));
    for step in 1..=5 {
        // Turn so the view changes from frame to frame.
        env.step(3).unwrap();
        images.push(saved_grayscale(&env, &dir.join(format!("{step}.png"))));
        assert_ne!(
            images[step],
            images[step - 1],
            "step {step}: the view did not change"
        );
        // Oldest first: frame k holds the image of step (step - 3 + k), clamped at the reset image.
        for k in 0..4 {
            let source = (step + k).saturating_sub(3);
            assert_eq!(
                &env.observation()[k * frame..(k + 1) * frame],
                &images[source][..],
                "step {step}, frame {k}"
            );
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A GIF stores each frame as the rectangle that changed since the frame before, with the exact colours
/// of that rectangle: decoded, every frame is the recorded image pixel for pixel (as long as no rectangle
/// needs more than 256 colours, when NeuQuant reduces them; this episode's do not, checked here).
#[test]
fn a_gif_decodes_to_the_recorded_frames() {
    use image::AnimationDecoder;
    let task = load("collect");
    let mut env = Env::new(&task).unwrap();
    env.reset(7);
    let mut gif = robobo_sim::GifRecorder::new(160, 150);
    gif.record(&env);
    for step in 0..40 {
        env.step([0, 0, 1, 3, 4][step % 5]).unwrap();
        gif.record(&env);
    }
    for (i, frame) in gif.frames().iter().enumerate() {
        let colours: std::collections::HashSet<_> = frame.pixels().collect();
        assert!(colours.len() <= 256, "frame {i} has {} colours", colours.len());
    }
    let dir = std::env::temp_dir().join(format!("robobo-sim-gif-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    gif.save(dir.join("ep.gif")).unwrap();
    let file = std::io::BufReader::new(std::fs::File::open(dir.join("ep.gif")).unwrap());
    let decoded: Vec<image::Frame> = image::codecs::gif::GifDecoder::new(file)
        .unwrap()
        .into_frames()
        .collect::<Result<_, _>>()
        .unwrap();
    assert_eq!(decoded.len(), gif.frames().len());
    let mut moved = 0;
    for (i, (decoded, recorded)) in decoded.iter().zip(gif.frames()).enumerate() {
        let rgb = image::DynamicImage::ImageRgba8(decoded.buffer().clone()).into_rgb8();
        assert!(rgb == *recorded, "frame {i} differs from the recorded image");
        assert_eq!(decoded.delay().numer_denom_ms(), (150, 1));
        moved += usize::from(i > 0 && recorded != &gif.frames()[i - 1]);
    }
    assert!(
        moved > 30,
        "only {moved} frames changed: the episode does not test the rectangles"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_continuous_drive_of_an_actions_duration_is_that_actions_step() {
    // drive(100, 100, 300) runs the same drive loop as action 0 = (100, 100) for 0.3 s: every signal is
    // bit-identical except `action` (-1 for a continuous drive).
    let mut stepped = Env::new(&empty()).unwrap();
    let mut driven = Env::new(&empty()).unwrap();
    stepped.reset(5);
    driven.reset(5);
    for _ in 0..4 {
        stepped.step(0).unwrap();
        driven.drive(100.0, 100.0, 300.0).unwrap();
    }
    stepped.step(1).unwrap();
    driven.drive(-50.0, 50.0, 300.0).unwrap();
    let action = signal_index("action").unwrap();
    for (i, name) in SIGNAL_NAMES.iter().enumerate() {
        if i != action {
            assert_eq!(
                stepped.signals()[i].to_bits(),
                driven.signals()[i].to_bits(),
                "{name}"
            );
        }
    }
    assert_eq!(sig(&driven, "action"), -1.0);
    assert_eq!(sig(&stepped, "action"), 1.0);
    assert_eq!(stepped.observation(), driven.observation());
    assert_eq!(stepped.episode_metrics(), driven.episode_metrics());
    assert_eq!(stepped.sim_time(), driven.sim_time());
    assert!((driven.sim_time() - 1.5).abs() < 1e-12);
}

#[test]
fn drive_rounds_up_to_physics_steps_clamps_commands_and_counts_encoder_turns() {
    let mut env = Env::new(&empty()).unwrap();
    env.reset(1);
    // 0 ms changes nothing; 30 ms is one 50 ms physics step; 150 clamps to 100 (0.40 m/s).
    env.drive(100.0, 100.0, 0.0).unwrap();
    assert_eq!(env.sim_time(), 0.0);
    assert_eq!(env.wheel_commands(), (0.0, 0.0));
    env.drive(150.0, 150.0, 30.0).unwrap();
    assert!((env.sim_time() - 0.05).abs() < 1e-12);
    assert_eq!(env.wheel_commands(), (100.0, 100.0));
    let (x, y, heading) = env.robot_pose();
    assert!((x - 0.02).abs() < 1e-4, "x = {x}");
    assert!(y.abs() < 1e-5 && heading.abs() < 1e-5);
    // One second at (100, 50): left rim 0.40 m, right 0.20 m; the encoders read arc / wheel radius.
    env.drive(100.0, 50.0, 1000.0).unwrap();
    assert!((env.sim_time() - 1.05).abs() < 1e-9);
    let (left, right) = env.wheel_angles();
    let expected_left = (0.02 + 0.40) / robobo::WHEEL_RADIUS;
    let expected_right = (0.02 + 0.20) / robobo::WHEEL_RADIUS;
    assert!(
        (left - expected_left).abs() < 1e-9,
        "left {left} vs {expected_left}"
    );
    assert!(
        (right - expected_right).abs() < 1e-9,
        "right {right} vs {expected_right}"
    );
    // It turned right: (0.2 - 0.4) / 0.1505 rad/s for 1 s.
    let (_, _, heading) = env.robot_pose();
    assert!(
        (heading - (-0.2 / robobo::TRACK)).abs() < 2e-3,
        "heading {heading}"
    );
    // A reset starts the clock and the encoders again.
    env.reset(1);
    assert_eq!((env.sim_time(), env.wheel_angles()), (0.0, (0.0, 0.0)));
}

#[test]
fn drive_runs_on_past_the_time_limit_while_step_stops() {
    let src = std::fs::read_to_string(tasks_dir().join("avoid.ron")).unwrap();
    let task = Task::from_ron_str(&src.replace("time_limit: 200,", "time_limit: 2,"), "avoid.ron").unwrap();
    let mut env = Env::new(&task).unwrap();
    env.reset(3);
    env.step(0).unwrap();
    assert!(env.step(0).unwrap().truncated);
    assert!(matches!(env.step(0).unwrap_err().kind(), ErrorKind::EpisodeOver));
    for _ in 0..5 {
        assert!(!env.drive(20.0, 20.0, 100.0).unwrap().truncated);
    }
    assert_eq!(env.episode_metrics().steps, 7);
}

#[test]
fn set_robot_pose_teleports_and_senses_a_wall_at_the_formulas_value() {
    // One ray per sensor in the test scene: FrontC 10 cm from the +x wall reads 0.1288 * 0.1^-1.7887.
    let mut env = Env::new(&empty()).unwrap();
    env.reset(1);
    let front_c = robobo_sim::IR_SENSORS[4];
    assert_eq!(front_c.name, "FrontC");
    env.set_robot_pose(1.0 - 0.10 - front_c.x, 0.25, 0.0).unwrap();
    let (x, y, heading) = env.robot_pose();
    assert!((x - (0.9 - front_c.x)).abs() < 1e-6 && (y - 0.25).abs() < 1e-6 && heading == 0.0);
    assert!(
        (env.ir()[4] - ir_intensity(0.10)).abs() < 1e-3,
        "FrontC {}",
        env.ir()[4]
    );
    assert_eq!(env.ir()[4], sig(&env, "ir_front_c"));
    // The back sensors see the -x wall 2 m - 0.10 m - ... away: out of the 0.5 m range.
    assert_eq!(env.ir()[6], 0.0);
    // Driving on from there touches the wall and counts a collision.
    env.drive(50.0, 50.0, 1000.0).unwrap();
    assert_eq!(env.episode_metrics().collisions, 1);
    assert!(env.robot_pose().0 < 1.0 - robobo::BODY_FRONT + 1e-3);
}

#[test]
fn a_3d_ray_grid_reads_the_floor_and_a_wall_at_the_formulas_value() {
    let mut task = empty();
    task.ir.range = 0.4;
    task.ir.grid = Some(robobo::GAZEBO_IR_GRID);
    let mut env = Env::new(&task).unwrap();
    env.reset(1);
    let grid = robobo::GAZEBO_IR_GRID;
    let angle = |(a, b): (f64, f64), k: usize| a + (b - a) * k as f64 / 3.0;
    // A level sensor (FrontC, 3.1 cm up) facing a wall D ahead: each ray meets the wall at
    // D / (cos(elevation) cos(azimuth)), unless its downward row meets the floor first, at
    // height / sin(-elevation).
    let level = |d: f64| -> f64 {
        let mut sum = 0.0;
        for c in 0..4 {
            for r in 0..4 {
                let (h, v) = (angle(grid.azimuth_rad, c), angle(grid.elevation_rad, r));
                let mut along = d / (v.cos() * h.cos());
                if v < 0.0 {
                    along = along.min(grid.height[4] / -v.sin());
                }
                if along <= 0.4 {
                    sum += ir_intensity(along);
                }
            }
        }
        sum
    };
    // Nothing near: only the lowest row (-0.12 rad) reaches the floor within range, at 0.0310 / sin(0.12)
    // = 0.2588 m: 4 rays of 1.445 each.
    env.set_robot_pose(0.0, 0.0, 0.0).unwrap();
    let floor_only = 4.0 * ir_intensity(0.0310 / 0.12f64.sin());
    assert!((floor_only - 5.78).abs() < 0.01, "{floor_only}");
    assert!((level(10.0) - floor_only).abs() < 1e-12);
    assert!((env.ir()[4] - floor_only).abs() < 1e-3, "FrontC {}", env.ir()[4]);
    // The pitched sensors see more of the floor (12 of their 16 rays within 0.4 m); left and right alike.
    let (front_l, front_r, back_c) = (env.ir()[2], env.ir()[3], env.ir()[6]);
    assert!(front_l > 40.0 && front_l < 80.0, "FrontL {front_l}");
    assert!((front_l - front_r).abs() < 1e-9 && back_c > 40.0);
    // A wall 2, 5, 10 and 20 cm ahead of FrontC.
    let front_c = robobo_sim::IR_SENSORS[4];
    for d in [0.02, 0.05, 0.10, 0.20] {
        env.set_robot_pose(1.0 - d - front_c.x, 0.0, 0.0).unwrap();
        let expected = level(d);
        assert!(
            (env.ir()[4] - expected).abs() < 1e-3 * expected,
            "FrontC at {d} m: {} against {expected}",
            env.ir()[4]
        );
    }
    // The planar fan of the same task file is unchanged: one ray, 0.5 m range, no floor.
    let mut planar = Env::new(&empty()).unwrap();
    planar.reset(1);
    planar.set_robot_pose(0.0, 0.0, 0.0).unwrap();
    assert_eq!(planar.ir()[4], 0.0);
}

#[test]
fn bad_drive_pose_and_camera_arguments_are_errors_naming_the_argument() {
    let mut env = Env::new(&empty()).unwrap();
    env.reset(1);
    type Call = Box<dyn Fn(&mut Env) -> Result<(), robobo_sim::SimError>>;
    let cases: [(&str, Call); 6] = [
        (
            "left_speed",
            Box::new(|e| e.drive(f64::NAN, 0.0, 100.0).map(|_| ())),
        ),
        (
            "right_speed",
            Box::new(|e| e.drive(0.0, f64::INFINITY, 100.0).map(|_| ())),
        ),
        ("millis", Box::new(|e| e.drive(10.0, 10.0, -1.0).map(|_| ()))),
        ("x", Box::new(|e| e.set_robot_pose(1.5, 0.0, 0.0))),
        ("heading", Box::new(|e| e.set_robot_pose(0.0, 0.0, f64::NAN))),
        ("tilt_deg", Box::new(|e| e.set_camera_pan_tilt(0.0, 120.0))),
    ];
    for (argument, call) in cases {
        let err = call(&mut env).unwrap_err();
        assert!(
            matches!(err.kind(), ErrorKind::Argument { name, .. } if *name == argument),
            "{argument}: {err}"
        );
        assert!(
            err.to_string().starts_with(&format!("argument `{argument}`: ")),
            "{err}"
        );
    }
    // Nothing moved.
    assert_eq!(env.sim_time(), 0.0);
}

#[test]
fn panning_the_camera_half_round_loses_the_food_ahead() {
    let mut env = Env::new(&food_at(0.5, 0.0)).unwrap();
    env.reset(1);
    assert!(sig(&env, "green_center") > 0.5);
    env.set_camera_pan_tilt(180.0, -20.0).unwrap();
    assert_eq!(sig(&env, "green_center"), 0.0);
    env.set_camera_pan_tilt(0.0, -20.0).unwrap();
    assert!(sig(&env, "green_center") > 0.5);
}

/// A task whose camera can see nothing green or red (no food, target or block, no pixel observation)
/// skips the render at every step: its features and camera signals are the zeros a render would give,
/// and `camera_image` still shows what the camera sees, the frame an explicit render gives.
#[test]
fn a_camera_that_can_see_no_colour_is_rendered_only_for_pictures() {
    for (name, colourless) in [
        ("avoid", true),
        ("explore", true),
        ("collect", false),
        ("push_home", false),
        ("touch_front", false),
        ("touch_any_pixels", false),
    ] {
        assert_eq!(load(name).camera_sees_no_colour(), colourless, "{name}");
    }
    let task = load("avoid");
    let mut skipping = Env::new(&task).unwrap();
    let mut explicit = Env::new(&task).unwrap();
    explicit.set_camera_on_demand(true);
    let mut obstacle_pixels = 0;
    for step in 0..200 {
        let action = step % skipping.num_actions();
        skipping.step(action).unwrap();
        explicit.step(action).unwrap();
        explicit.render_camera_now();
        assert_eq!(
            skipping.camera_features(),
            explicit.camera_features(),
            "step {step}"
        );
        assert_eq!(skipping.signals(), explicit.signals(), "step {step}");
        let (a, b) = (skipping.camera_image(), explicit.camera_image());
        for c in 0..a.width() {
            for r in 0..a.height() {
                assert_eq!(a.rgb(c, r), b.rgb(c, r), "step {step} pixel ({c}, {r})");
                obstacle_pixels += usize::from(a.material(c, r) == robobo_sim::Material::Obstacle);
            }
        }
    }
    assert!(
        obstacle_pixels > 1000,
        "the frames showed {obstacle_pixels} obstacle pixels"
    );
}

#[test]
fn an_on_demand_camera_renders_only_when_asked_and_then_as_always() {
    let mut always = Env::new(&food_at(0.5, 0.0)).unwrap();
    let mut lazy = Env::new(&food_at(0.5, 0.0)).unwrap();
    always.reset(1);
    lazy.reset(1);
    lazy.set_camera_on_demand(true);
    // Turn away from the food: the always-rendering camera loses it, the lazy one keeps the last frame.
    always.drive(-50.0, 50.0, 1000.0).unwrap();
    lazy.drive(-50.0, 50.0, 1000.0).unwrap();
    assert_eq!(always.camera_features().green, [0.0; 3]);
    assert!(lazy.camera_features().green[1] > 0.5);
    lazy.render_camera_now();
    assert_eq!(lazy.camera_features(), always.camera_features());
    assert_eq!(lazy.ir(), always.ir());
}

/// The explore scene: the test scene with one interior wall whose near face is 0.3 m ahead of the start.
fn walled() -> Task {
    scene(
        "Explore",
        "walls: [(from: (0.3, -0.3), to: (0.34, 0.3))],\n    pusher: false,",
    )
}

#[test]
fn an_interior_wall_blocks_the_robot_and_its_sensors_see_it() {
    let mut env = Env::new(&walled()).unwrap();
    env.reset(0);
    // At the start the front-centre ray sees the wall within its 0.5 m range.
    assert!(sig(&env, "ir_front_c") > 0.0);
    // Full speed, 0.12 m a step: free, the axle would reach 0.48 m after 4 steps; the body's front
    // (0.053 m ahead of the axle) meets the wall's face at 0.3 m.
    let mut collided = Vec::new();
    for _ in 0..4 {
        env.step(0).unwrap();
        collided.push(sig(&env, "collided"));
    }
    let (x, y, _) = env.robot_pose();
    assert_eq!(&collided[..2], [0.0, 0.0], "the first 0.24 m are free");
    assert_eq!(collided[3], 1.0, "{collided:?}");
    assert!(
        x > 0.3 - 0.053 - 0.005 && x < 0.3 - 0.053 + 0.002,
        "stopped at x {x}"
    );
    assert!(y.abs() < 1e-3);
    assert!(env.episode_metrics().collisions >= 1);
    // Interior walls are obstacles, not the arena's walls.
    assert_eq!(sig(&env, "wall_hit"), 0.0);
}

#[test]
fn coverage_counts_the_hand_computed_cells_of_a_scripted_path() {
    // The 2 m arena's 10 cm grid: 20 x 20 cells, the start (0, 0) in column 10, row 10. A wall out of
    // the way.
    let task = scene(
        "Explore",
        "walls: [(from: (-0.7, -0.7), to: (-0.6, -0.6))],\n    pusher: false,",
    );
    let mut env = Env::new(&task).unwrap();
    env.reset(0);
    assert_eq!(sig(&env, "cells_visited"), 1.0);
    // "slow" (30, 30): 0.12 m/s, 0.036 m a step. Seven steps along +x: x = 0.036, ..., 0.108 (column 11
    // entered at step 3), ..., 0.216 (column 12 at step 6), 0.252.
    let mut new = Vec::new();
    for _ in 0..7 {
        env.step(4).unwrap();
        new.push(sig(&env, "new_cells"));
    }
    assert_eq!(new, [0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 0.0]);
    let (x, y, _) = env.robot_pose();
    assert!((x - 0.252).abs() < 1e-4 && y.abs() < 1e-4, "({x}, {y})");
    // Face +y where it stands (a teleport visits nothing), then seven steps up: rows 11 and 12.
    env.set_robot_pose(x, y, std::f64::consts::FRAC_PI_2).unwrap();
    for _ in 0..7 {
        env.step(4).unwrap();
    }
    let visited: Vec<(usize, usize)> = (0..20)
        .flat_map(|row| (0..20).map(move |column| (column, row)))
        .filter(|&(column, row)| env.coverage().is_visited(column, row))
        .collect();
    assert_eq!(visited, [(10, 10), (11, 10), (12, 10), (12, 11), (12, 12)]);
    let m = env.episode_metrics();
    assert_eq!(
        (m.cells_visited, m.primary, sig(&env, "cells_visited")),
        (5, 5.0, 5.0)
    );
    assert_eq!(m.secondary, Some(m.distance_without_collision));
    assert!((m.distance_without_collision - 0.504).abs() < 1e-3);
    // Only the start cell after a reset.
    env.reset(1);
    assert_eq!(
        (env.episode_metrics().cells_visited, sig(&env, "cells_visited")),
        (1, 1.0)
    );
}

#[test]
fn cells_are_not_covered_while_the_robot_touches_a_wall() {
    let mut env = Env::new(&walled()).unwrap();
    env.reset(0);
    // Up to the wall at full speed, then keep pushing: the axle stays at x ~ 0.247 (column 12).
    for _ in 0..10 {
        env.step(0).unwrap();
    }
    assert_eq!(sig(&env, "collided"), 1.0);
    let pressed = env.episode_metrics();
    assert_eq!(pressed.cells_visited, 3, "columns 10, 11 and 12 of row 10");
    assert!(pressed.distance_travelled > pressed.distance_without_collision);
}

#[test]
fn the_explore_task_keeps_its_golden_digest_over_the_whole_table() {
    // Pinned as the others (seed 42, 600 steps), over every signal, the coverage signals included.
    const GOLDEN_EXPLORE: u64 = 0xfe03e56f139f05ff;
    let digest = trajectory_digest_of(&load("explore"), 42, 600, SIGNAL_NAMES.len());
    assert_eq!(
        digest,
        trajectory_digest_of(&load("explore"), 42, 600, SIGNAL_NAMES.len())
    );
    assert_eq!(digest, GOLDEN_EXPLORE, "digest now: {digest:#018x}");
}
