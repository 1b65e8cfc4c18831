//! Machines in the reference implementation's text format (`tests/reference/`, copied from the public
//! `reward_machines` repository; see its README): every one imports, its RON loads and behaves
//! identically, hand-computed traces of the office world's four machines and of craft- and water-world
//! machines, an independent model of the reference's stepping checked on random proposition sequences,
//! automatic shaping on a hand-computed chain, and the malformed corpus in `tests/malformed_txt/`.

use std::fs;
use std::path::{Path, PathBuf};

use reward_fsm::{Counterfactual, ImportOptions, Machine, Semantics, TerminalKind};

fn dir(sub: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests").join(sub)
}

fn reference_files() -> Vec<PathBuf> {
    let mut files = Vec::new();
    for world in ["office", "craft", "water"] {
        let mut these: Vec<PathBuf> = fs::read_dir(dir("reference").join(world))
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|e| e == "txt"))
            .collect();
        these.sort();
        files.extend(these);
    }
    files
}

fn import(name: &str, semantics: Semantics) -> Machine {
    let path = dir("reference").join(name);
    let src = fs::read_to_string(&path).unwrap();
    let options = ImportOptions::default().with_semantics(semantics);
    Machine::from_reference_str(&src, name, &options).unwrap_or_else(|e| panic!("{e}"))
}

/// The signal values for a step on which exactly the propositions in `props` hold (the reference's
/// `true_props` string), in the machine's own signal order.
fn values(machine: &Machine, props: &str) -> Vec<f64> {
    machine
        .signal_names()
        .map(|name| if props.contains(name) { 1.0 } else { 0.0 })
        .collect()
}

/// One step as the reference reports it: phase before, phase after (`end` when the episode ended),
/// reward.
type RefStep = (String, String, f64);

/// Steps `machine` (gamma 0.9, no shaping) from a plain reset through `steps`, restarting after an end.
fn run(machine: &Machine, steps: &[&str]) -> Vec<RefStep> {
    let names: Vec<&str> = machine.signal_names().collect();
    let mut bound = machine.bind(&names, 0.9).unwrap();
    let phases: Vec<&str> = machine.phase_names().collect();
    let mut trace = Vec::new();
    for props in steps {
        if bound.has_ended() {
            bound.reset();
        }
        let outcome = bound.step(&values(machine, props)).unwrap();
        let after = if outcome.terminated() {
            "end".to_string()
        } else {
            phases[outcome.next_phase].to_string()
        };
        trace.push((phases[outcome.phase].to_string(), after, outcome.reward));
    }
    trace
}

fn steps(expected: &[(&str, &str, f64)]) -> Vec<RefStep> {
    expected
        .iter()
        .map(|(a, b, r)| (a.to_string(), b.to_string(), *r))
        .collect()
}

#[test]
fn every_machine_of_the_three_worlds_imports_and_its_ron_behaves_identically() {
    let files = reference_files();
    assert_eq!(files.len(), 24, "office 4, craft 10, water 10");
    for path in &files {
        let origin = path.display().to_string();
        for semantics in [Semantics::Reference, Semantics::AsCommented] {
            let src = fs::read_to_string(path).unwrap();
            let options = ImportOptions::default()
                .with_semantics(semantics)
                .with_automatic_shaping(Some(0.9));
            let machine =
                Machine::from_reference_str(&src, &origin, &options).unwrap_or_else(|e| panic!("{e}"));
            assert!(
                machine.warnings().is_empty(),
                "{origin}: {:?}",
                machine.warnings()
            );
            let ron = machine.to_ron().unwrap();
            let again =
                Machine::from_ron_str(&ron, "again.ron").unwrap_or_else(|e| panic!("{origin}: {e}\n{ron}"));
            assert_eq!(again, machine, "{origin}");
            assert_eq!(
                again.automatic_potentials(),
                machine.automatic_potentials(),
                "{origin}"
            );
            // Same steps on the same random proposition sequences.
            let props: Vec<String> = machine.signal_names().map(str::to_string).collect();
            let sequence = random_props(&props, 400, 7);
            let refs: Vec<&str> = sequence.iter().map(String::as_str).collect();
            assert_eq!(run(&again, &refs), run(&machine, &refs), "{origin}");
        }
        // Loading the path directly goes through the same importer (reference semantics).
        let direct = Machine::from_path(path).unwrap();
        assert_eq!(direct, import_default(path), "{origin}");
    }
}

fn import_default(path: &Path) -> Machine {
    let src = fs::read_to_string(path).unwrap();
    Machine::from_reference_str(&src, &path.display().to_string(), &ImportOptions::default()).unwrap()
}

#[test]
fn office_t1_coffee_then_office_and_the_decoration_quirk() {
    // f = coffee, g = office, n = decoration. u1 has the transition into terminal state 2 (reward 1), so
    // under the reference's code stepping on a decoration there pays that transition's reward.
    let reference = import("office/t1.txt", Semantics::Reference);
    let commented = import("office/t1.txt", Semantics::AsCommented);
    let walk = ["", "f", "", "g", "e", "f", "g"];
    let expected = steps(&[
        ("u0", "u0", 0.0),
        ("u0", "u1", 0.0),
        ("u1", "u1", 0.0),
        ("u1", "end", 1.0),
        ("u0", "u0", 0.0), // mail is not coffee
        ("u0", "u1", 0.0),
        ("u1", "end", 1.0),
    ]);
    assert_eq!(run(&reference, &walk), expected);
    assert_eq!(run(&commented, &walk), expected);
    // Decorations: no transition matches `n`.
    let walk = ["n", "f", "n"];
    assert_eq!(
        run(&reference, &walk),
        steps(&[("u0", "end", 0.0), ("u0", "u1", 0.0), ("u1", "end", 1.0)])
    );
    assert_eq!(
        run(&commented, &walk),
        steps(&[("u0", "end", 0.0), ("u0", "u1", 0.0), ("u1", "end", 0.0)])
    );
    let graph = reference.graph();
    let names: Vec<&str> = graph.terminals.iter().map(|t| t.name).collect();
    assert_eq!(names, ["u0_no_match", "u1_to_u2", "u1_no_match"]);
    assert_eq!(graph.terminals[2].reward, 1.0);
    assert_eq!(graph.terminals[2].guard, "!((!g && !n) || (g && !n))");
}

#[test]
fn office_t2_mail_then_office() {
    let machine = import("office/t2.txt", Semantics::Reference);
    let walk = ["g", "e", "f", "g", "n"];
    assert_eq!(
        run(&machine, &walk),
        steps(&[
            ("u0", "u0", 0.0), // the office before the mail: nothing
            ("u0", "u1", 0.0),
            ("u1", "u1", 0.0),
            ("u1", "end", 1.0),
            ("u0", "end", 0.0), // a decoration ends the episode
        ])
    );
}

#[test]
fn office_t3_coffee_and_mail_in_either_order_then_office() {
    let reference = import("office/t3.txt", Semantics::Reference);
    let commented = import("office/t3.txt", Semantics::AsCommented);
    let phases: Vec<&str> = reference.phase_names().collect();
    assert_eq!(phases, ["u0", "u2", "u3", "u4"]); // 1 is terminal; sorted as the reference sorts
    let walk = ["e", "g", "f", "g", "f", "", "e", "g", "ef", "f", "n"];
    let expected = [
        ("u0", "u2", 0.0),
        ("u2", "u2", 0.0), // the office without coffee
        ("u2", "u4", 0.0),
        ("u4", "end", 1.0),
        ("u0", "u3", 0.0), // coffee first
        ("u3", "u3", 0.0),
        ("u3", "u4", 0.0),
        ("u4", "end", 1.0),
        ("u0", "u2", 0.0), // both at once: `e&!n` is listed before `!e&f&!n`
        ("u2", "u4", 0.0),
        ("u4", "end", 1.0), // a decoration in u4: the reference pays u4's terminal reward
    ];
    assert_eq!(run(&reference, &walk), steps(&expected));
    let mut commented_expected = expected;
    commented_expected[10].2 = 0.0;
    assert_eq!(run(&commented, &walk), steps(&commented_expected));
}

#[test]
fn office_t4_patrol_a_b_c_d() {
    let machine = import("office/t4.txt", Semantics::Reference);
    let walk = ["b", "a", "c", "b", "c", "d", "a", "n", "a", "b", "c", "n"];
    assert_eq!(
        run(&machine, &walk),
        steps(&[
            ("u0", "u0", 0.0),
            ("u0", "u1", 0.0),
            ("u1", "u1", 0.0),
            ("u1", "u2", 0.0),
            ("u2", "u3", 0.0),
            ("u3", "end", 1.0),
            ("u0", "u1", 0.0),
            ("u1", "end", 0.0), // decoration in u1: u1 has no terminal transition
            ("u0", "u1", 0.0),
            ("u1", "u2", 0.0),
            ("u2", "u3", 0.0),
            ("u3", "end", 1.0), // decoration in u3: d's reward under the reference's code
        ])
    );
}

#[test]
fn craft_t1_and_t10() {
    // t1: get wood (a) then use the toolshed (b). Every valuation matches a transition: no fall-off.
    let machine = import("craft/t1.txt", Semantics::Reference);
    assert!(machine.terminal_names().all(|t| !t.ends_with("no_match")));
    assert_eq!(
        run(&machine, &["b", "ab", "a", "b"]),
        steps(&[
            ("u0", "u0", 0.0),
            ("u0", "u1", 0.0),
            ("u1", "u1", 0.0),
            ("u1", "end", 1.0)
        ])
    );
    // t10: a, c, f and b in an order the machine allows, then h.
    let machine = import("craft/t10.txt", Semantics::Reference);
    assert_eq!(
        run(&machine, &["af", "c", "b", "f", "b", "h"]),
        steps(&[
            ("u0", "u1", 0.0), // `a` is listed before `f`
            ("u1", "u3", 0.0),
            ("u3", "u3", 0.0),
            ("u3", "u6", 0.0),
            ("u6", "u7", 0.0),
            ("u7", "end", 1.0),
        ])
    );
    assert_eq!(
        run(&machine, &["f", "a", "c", "b", "h"]),
        steps(&[
            ("u0", "u4", 0.0),
            ("u4", "u5", 0.0),
            ("u5", "u6", 0.0),
            ("u6", "u7", 0.0),
            ("u7", "end", 1.0),
        ])
    );
}

#[test]
fn water_t1_t4_and_t10() {
    // t1 starts in state 1: touch a, then b.
    let machine = import("water/t1.txt", Semantics::Reference);
    assert_eq!(machine.phase_names().collect::<Vec<_>>(), ["u0", "u1"]);
    assert_eq!(machine.initial_phase(), 1);
    assert_eq!(
        run(&machine, &["b", "a", "a", "b"]),
        steps(&[
            ("u1", "u1", 0.0),
            ("u1", "u0", 0.0),
            ("u0", "u0", 0.0),
            ("u0", "end", 1.0)
        ])
    );
    // t10: d, e, f, each alone; anything else falls off (in state 3, with the reference's reward 1).
    let reference = import("water/t10.txt", Semantics::Reference);
    let commented = import("water/t10.txt", Semantics::AsCommented);
    let walk = ["", "d", "", "e", "f", "a", "d", "e", "de"];
    let expected = [
        ("u1", "u1", 0.0),
        ("u1", "u2", 0.0),
        ("u2", "u2", 0.0),
        ("u2", "u3", 0.0),
        ("u3", "end", 1.0),
        ("u1", "end", 0.0),
        ("u1", "u2", 0.0),
        ("u2", "u3", 0.0),
        ("u3", "end", 1.0), // two propositions at once in state 3
    ];
    assert_eq!(run(&reference, &walk), steps(&expected));
    let mut commented_expected = expected;
    commented_expected[8].2 = 0.0;
    assert_eq!(run(&commented, &walk), steps(&commented_expected));
    // t4 (initial 1, terminal 4) on a walk through its branches.
    let machine = import("water/t4.txt", Semantics::Reference);
    let src = fs::read_to_string(dir("reference/water/t4.txt")).unwrap();
    let model = ReferenceModel::parse(&src);
    let walk = ["a", "c", "b", "", "d", "ab", "c", "b", "d"];
    assert_eq!(run(&machine, &walk), model.run(&walk));
}

/// An independent model of the reference's `RewardMachine` (written from its documented behaviour, for
/// these tests): transitions kept per (state, next state) with terminal states folded into one id -1,
/// first match in that order, a step matching nothing goes to -1 and pays what `delta_r[u1][-1]` holds.
struct ReferenceModel {
    initial: i64,
    delta: Vec<(i64, Vec<Edge>)>,
}

/// A transition of the model: next state (-1 terminal), formula, reward.
type Edge = (i64, String, f64);

impl ReferenceModel {
    fn parse(src: &str) -> Self {
        let lines: Vec<&str> = src.lines().collect();
        let value = |l: &str| l.split('#').next().unwrap().trim().to_string();
        let initial: i64 = value(lines[0]).parse().unwrap();
        let terminals: Vec<i64> = value(lines[1])
            .trim_matches(['[', ']'])
            .split(',')
            .filter(|s| !s.trim().is_empty())
            .map(|s| s.trim().parse().unwrap())
            .collect();
        let mut delta: Vec<(i64, Vec<Edge>)> = Vec::new();
        for line in &lines[2..] {
            let quote = line.find('\'').unwrap();
            let end = line[quote + 1..].find('\'').unwrap() + quote + 1;
            let states: Vec<i64> = line[1..quote]
                .split(',')
                .filter(|s| !s.trim().is_empty())
                .map(|s| s.trim().parse().unwrap())
                .collect();
            let formula = line[quote + 1..end].to_string();
            let reward: f64 = line[end..]
                .split("ConstantRewardFunction(")
                .nth(1)
                .unwrap()
                .split(')')
                .next()
                .unwrap()
                .parse()
                .unwrap();
            let (u1, mut u2) = (states[0], states[1]);
            if terminals.contains(&u1) {
                continue;
            }
            if terminals.contains(&u2) {
                u2 = -1;
            }
            let i = delta.iter().position(|(u, _)| *u == u1).unwrap_or_else(|| {
                delta.push((u1, Vec::new()));
                delta.len() - 1
            });
            match delta[i].1.iter_mut().find(|(v, _, _)| *v == u2) {
                Some(entry) => *entry = (u2, formula, reward),
                None => delta[i].1.push((u2, formula, reward)),
            }
        }
        ReferenceModel { initial, delta }
    }

    fn holds(formula: &str, props: &str) -> bool {
        if formula.contains('|') {
            return formula.split('|').any(|f| Self::holds(f, props));
        }
        if formula.contains('&') {
            return formula.split('&').all(|f| Self::holds(f, props));
        }
        if let Some(rest) = formula.strip_prefix('!') {
            return !Self::holds(rest, props);
        }
        match formula {
            "True" => true,
            "False" => false,
            _ => props.contains(formula),
        }
    }

    fn step(&self, u: i64, props: &str) -> (i64, f64) {
        let out = &self.delta.iter().find(|(s, _)| *s == u).unwrap().1;
        let next = out
            .iter()
            .find(|(_, f, _)| Self::holds(f, props))
            .map_or(-1, |(v, _, _)| *v);
        let reward = out
            .iter()
            .find(|(v, _, _)| *v == next)
            .map_or(0.0, |(_, _, r)| *r);
        (next, reward)
    }

    fn run(&self, steps: &[&str]) -> Vec<RefStep> {
        let mut u = self.initial;
        let mut trace = Vec::new();
        for props in steps {
            let (next, reward) = self.step(u, props);
            let after = if next == -1 {
                "end".to_string()
            } else {
                format!("u{next}")
            };
            trace.push((format!("u{u}"), after, reward));
            u = if next == -1 { self.initial } else { next };
        }
        trace
    }
}

/// `n` steps of true-proposition strings: mostly none or one proposition, sometimes two, from a fixed
/// linear congruential stream (reproducible from `seed`).
fn random_props(props: &[String], n: usize, seed: u64) -> Vec<String> {
    let mut state = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    let mut next = move || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (state >> 33) as usize
    };
    (0..n)
        .map(|_| {
            let mut s = String::new();
            let count = [0, 1, 1, 1, 2][next() % 5];
            for _ in 0..count {
                let p = &props[next() % props.len()];
                if !s.contains(p.as_str()) {
                    s.push_str(p);
                }
            }
            s
        })
        .collect()
}

#[test]
fn every_machine_steps_as_the_reference_model_on_random_walks() {
    for path in reference_files() {
        let src = fs::read_to_string(&path).unwrap();
        let model = ReferenceModel::parse(&src);
        let machine = import_default(&path);
        let props: Vec<String> = machine.signal_names().map(str::to_string).collect();
        for seed in 0..5 {
            let walk = random_props(&props, 300, seed);
            let walk: Vec<&str> = walk.iter().map(String::as_str).collect();
            assert_eq!(
                run(&machine, &walk),
                model.run(&walk),
                "{} seed {seed}",
                path.display()
            );
        }
    }
}

/// The reference's `value_iteration` over the model's transitions (non-constant rewards do not occur).
fn reference_values(model: &ReferenceModel, gamma: f64) -> Vec<(i64, f64)> {
    let mut states: Vec<i64> = model.delta.iter().map(|(u, _)| *u).collect();
    for (_, out) in &model.delta {
        for (v, _, _) in out {
            if *v != -1 && !states.contains(v) {
                states.push(*v);
            }
        }
    }
    states.sort_unstable();
    let mut v: Vec<(i64, f64)> = states.iter().map(|&u| (u, 0.0)).collect();
    let value_of = |v: &[(i64, f64)], u: i64| v.iter().find(|(s, _)| *s == u).map_or(0.0, |(_, x)| *x);
    loop {
        let mut error: f64 = 0.0;
        for i in 0..v.len() {
            let u = v[i].0;
            let out = &model.delta.iter().find(|(s, _)| *s == u).unwrap().1;
            let best = out
                .iter()
                .map(|(next, _, r)| r + gamma * value_of(&v, *next))
                .fold(f64::NEG_INFINITY, f64::max);
            error = error.max((best - v[i].1).abs());
            v[i].1 = best;
        }
        if error <= 1e-7 {
            break;
        }
    }
    v
}

#[test]
fn automatic_potentials_match_the_reference_value_iteration_on_every_machine() {
    for path in reference_files() {
        let src = fs::read_to_string(&path).unwrap();
        let model = ReferenceModel::parse(&src);
        let options = ImportOptions::default()
            .with_semantics(Semantics::Reference)
            .with_automatic_shaping(Some(0.9));
        let machine = Machine::from_reference_str(&src, "m.txt", &options).unwrap();
        let potentials = machine.automatic_potentials().unwrap();
        for (u, value) in reference_values(&model, 0.9) {
            let p = machine.phase_index(&format!("u{u}")).unwrap();
            assert!(
                (potentials[p] + value).abs() < 1e-12,
                "{} u{u}: {} vs -{value}",
                path.display(),
                potentials[p]
            );
        }
    }
}

const CHAIN: &str = "0 # initial state
[3] # terminal state
(0,0,'!a',ConstantRewardFunction(0))
(0,1,'a',ConstantRewardFunction(0))
(1,1,'!b',ConstantRewardFunction(0))
(1,2,'b',ConstantRewardFunction(0))
(2,2,'!c',ConstantRewardFunction(0))
(2,3,'c',ConstantRewardFunction(1))";

#[test]
fn automatic_shaping_on_a_hand_computed_chain() {
    // v(u2) = max(0.9 v(u2), 1) = 1, v(u1) = max(0.9 v(u1), 0.9 v(u2)) = 0.9, v(u0) = 0.81; Phi = -v.
    let options = ImportOptions::default()
        .with_semantics(Semantics::Reference)
        .with_automatic_shaping(Some(0.9));
    let machine = Machine::from_reference_str(CHAIN, "chain.txt", &options).unwrap();
    let potentials = machine.automatic_potentials().unwrap();
    for (p, expected) in potentials.iter().zip([-0.81, -0.9, -1.0]) {
        assert!((p - expected).abs() < 1e-12, "{potentials:?}");
    }
    assert!(machine.has_shaping());
    // Shaping gamma * Phi(next) - Phi(current) with the learner's gamma 0.5 (the value iteration's own
    // discount is the file's 0.9): from a plain reset Phi(u0) is already -0.81 (a constant).
    let mut bound = machine.bind(&["a", "b", "c"], 0.5).unwrap();
    let rewards: Vec<f64> = [
        [0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [0.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [0.0, 0.0, 1.0],
    ]
    .iter()
    .map(|v| bound.step(v).unwrap().reward)
    .collect();
    let expected = [
        0.5 * -0.81 + 0.81, // stay in u0: 0.405
        0.5 * -0.9 + 0.81,  // u0 -> u1: 0.36
        0.5 * -0.9 + 0.9,   // stay in u1: 0.45
        -0.5 + 0.9,         // u1 -> u2: 0.5 * -1 + 0.9 = 0.4
        1.0 + 0.0 + 1.0,    // u2 -> end: reward 1, Phi(end) = 0, minus Phi(u2) = -1
    ];
    for (r, e) in rewards.iter().zip(expected) {
        assert!((r - e).abs() < 1e-12, "{rewards:?} vs {expected:?}");
    }
    // The RON form declares it and gives the same potentials.
    let ron = machine.to_ron().unwrap();
    assert!(
        ron.contains("shaping: Automatic(\n        gamma: 0.9,\n    )"),
        "{ron}"
    );
    let again = Machine::from_ron_str(&ron, "chain.ron").unwrap();
    assert_eq!(again.automatic_potentials(), Some(potentials));
    // Counterfactuals from every phase carry the constant potentials too.
    let mut bound = machine.bind(&["a", "b", "c"], 0.5).unwrap();
    let mut out = vec![Counterfactual::default(); 3];
    bound
        .evaluate_from_every_phase(&[0.0, 1.0, 0.0], &mut out)
        .unwrap();
    let from_u1 = bound.counterfactual(1).unwrap();
    assert_eq!(from_u1.next_phase, 2);
    assert_eq!(from_u1.transition.map(|t| t.name), Some("u1_to_u2"));
    assert!((from_u1.reward - (-0.5 + 0.9)).abs() < 1e-12);
    assert!((out[0].reward - (0.5 * -0.81 + 0.81)).abs() < 1e-12);
}

#[test]
fn automatic_shaping_in_ron_and_its_errors() {
    let machine = |shaping: &str, potential: &str| {
        format!(
            r#"Machine(
    signals: {{ "done": Bool }},
    initial: "a",
    shaping: {shaping},
    phases: [
        Phase(name: "a", terms: [Term(name: "step", weight: -1.0, expr: "1")], transitions: [Transition(name: "go", to: "b", when: "done", bonus: 2.0)]{potential}),
        Phase(name: "b", on_enter: 1.0),
    ],
    terminals: [Terminal(name: "finished", kind: Terminated, when: "done", reward: 5.0, phases: ["b"]), Terminal(name: "limit", kind: Truncated, when: "episode_step > 9")],
)"#
        )
    };
    // v(b) = max(0 + 0.5 v(b), 5) = 5 (the time limit is not a way out); v(a) = max(-1 + 0.5 v(a), 2 + 1 + 0.5 * 5) = 5.5.
    let m = Machine::from_ron_str(&machine("Automatic(gamma: 0.5)", ""), "auto.ron").unwrap();
    assert_eq!(m.automatic_potentials(), Some(&[-5.5, -5.0][..]));
    let graph = m.graph();
    assert_eq!(graph.phases[0].automatic_potential, Some(-5.5));
    let e = Machine::from_ron_str(&machine("Automatic(gamma: 1.0)", ""), "auto.ron").unwrap_err();
    assert_eq!(
        e.to_string(),
        "auto.ron:4:14: machine shaping: the value iteration's gamma must be in [0, 1), found 1"
    );
    let e = Machine::from_ron_str(
        &machine("Automatic(gamma: 0.5)", r#", potential: "1""#),
        "auto.ron",
    )
    .unwrap_err();
    assert_eq!(
        e.to_string(),
        "auto.ron:6:165: phase \"a\", potential: `shaping: Automatic(...)` computes every phase's potential: remove this one"
    );
    let e = Machine::from_ron_str(&machine("Manual(gamma: 0.5)", ""), "auto.ron").unwrap_err();
    assert_eq!(e.kind(), reward_fsm::ErrorKind::RonSyntax);
    assert_eq!((e.line(), e.column()), (Some(4), Some(14)), "{e}");
}

#[test]
fn the_terminal_of_an_imported_machine_is_terminated() {
    let machine = import("office/t2.txt", Semantics::Reference);
    let names: Vec<&str> = machine.signal_names().collect();
    assert_eq!(names, ["e", "g", "n"]);
    let mut bound = machine.bind(&names, 0.9).unwrap();
    bound.step(&[1.0, 0.0, 0.0]).unwrap();
    let outcome = bound.step(&[0.0, 1.0, 0.0]).unwrap();
    assert_eq!(
        outcome.termination.map(|t| (t.kind, t.reason)),
        Some((TerminalKind::Terminated, "u1_to_u2"))
    );
}

/// Every file in `tests/malformed_txt/` fails with exactly the text of its `.expected` sibling.
#[test]
fn every_malformed_txt_file_gives_its_exact_error() {
    let dir = dir("malformed_txt");
    let mut files: Vec<_> = fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "txt"))
        .collect();
    files.sort();
    assert!(files.len() >= 20, "the corpus has only {} files", files.len());
    let failures = expected_files::mismatches(&files, |file| {
        let name = file.file_name().unwrap().to_string_lossy().to_string();
        let bytes = fs::read(file).unwrap();
        let origin = format!("malformed_txt/{name}");
        // Through the bytes, as `from_path` reads them (some files are not UTF-8 on purpose).
        let actual = match std::str::from_utf8(&bytes) {
            Ok(src) => match Machine::from_source(src, &origin) {
                Ok(_) => "<loaded without error>".to_string(),
                Err(error) => error.to_string(),
            },
            Err(_) => match Machine::from_path(file) {
                Ok(_) => "<loaded without error>".to_string(),
                Err(error) => error.to_string().replace(&file.display().to_string(), &origin),
            },
        };
        (name.to_string(), actual)
    });
    assert!(
        failures.is_empty(),
        "{} of {} differ:\n{}",
        failures.len(),
        files.len(),
        failures.join("\n")
    );
}

#[test]
fn files_that_are_not_utf8_get_located_errors_in_both_formats() {
    let tmp = std::env::temp_dir().join(format!("reward-fsm-encoding-{}", std::process::id()));
    fs::create_dir_all(&tmp).unwrap();
    let ron_latin1: &[u8] = b"Machine(\n    // \xe9tape\n    signals: {},\n)";
    let ron_bom: &[u8] = b"\xEF\xBB\xBFMachine(signals: {}, initial: \"a\", phases: [Phase(name: \"a\")])";
    let txt_latin1: &[u8] = b"0 # \xe9tat initial\n[1]\n(0,1,'a',ConstantRewardFunction(1))";
    let cases: [(&str, &[u8], &str); 3] = [
        (
            "latin1.ron",
            ron_latin1,
            "2:8: not UTF-8: byte 0xE9 cannot start or continue a character here",
        ),
        (
            "bom.ron",
            ron_bom,
            "1:1: the file starts with a byte-order mark (U+FEFF)",
        ),
        (
            "latin1.txt",
            txt_latin1,
            "1:5: not UTF-8: byte 0xE9 cannot start or continue a character here",
        ),
    ];
    for (name, bytes, expected) in cases {
        let path = tmp.join(name);
        fs::write(&path, bytes).unwrap();
        let error = Machine::from_path(&path).unwrap_err();
        assert_eq!(error.kind(), reward_fsm::ErrorKind::Encoding);
        let text = error.to_string();
        assert!(
            text.starts_with(&format!("{}:{expected}", path.display())),
            "{name}: {text}"
        );
    }
    fs::remove_dir_all(&tmp).unwrap();
}

/// Two lines for the same pair of states, and lines into two different terminal states: the reference's
/// dictionaries keep one transition per (state, next state), every terminal state being next state -1.
const DUPLICATES: &str = "0
[3, 4]
(0,1,'a',ConstantRewardFunction(1))
(0,3,'b',ConstantRewardFunction(5))
(0,1,'c',ConstantRewardFunction(2))
(0,4,'d',ConstantRewardFunction(7))
(1,1,'True',ConstantRewardFunction(0))";

#[test]
fn duplicate_pairs_and_several_terminal_states_under_both_semantics() {
    let options = |semantics| ImportOptions::default().with_semantics(semantics);
    let reference =
        Machine::from_reference_str(DUPLICATES, "dup.txt", &options(Semantics::Reference)).unwrap();
    let commented =
        Machine::from_reference_str(DUPLICATES, "dup.txt", &options(Semantics::AsCommented)).unwrap();
    // Each walk starts a new episode: u0 -> (something) ends or reaches u1, whose self-loop always holds.
    let first_step = |machine: &Machine, props: &str| {
        let names: Vec<&str> = machine.signal_names().collect();
        let mut bound = machine.bind(&names, 0.9).unwrap();
        let outcome = bound.step(&values(machine, props)).unwrap();
        let fired = match (outcome.termination, outcome.transition) {
            (Some(t), _) => t.reason.to_string(),
            (None, Some(t)) => t.name.to_string(),
            (None, None) => "-".to_string(),
        };
        (fired, outcome.reward)
    };
    // Reference: u0 keeps {1: 'c' reward 2, -1: 'd' reward 7}, in that order; `a` and `b` are gone, and
    // falling off pays the terminal entry's 7.
    let cases = [
        ("a", ("u0_no_match", 7.0), ("u0_to_u1", 1.0)),
        ("b", ("u0_no_match", 7.0), ("u0_to_u3", 5.0)),
        ("c", ("u0_to_u1", 2.0), ("u0_to_u1_2", 2.0)),
        ("d", ("u0_to_u3", 7.0), ("u0_to_u4", 7.0)),
        ("cd", ("u0_to_u1", 2.0), ("u0_to_u1_2", 2.0)),
        ("ab", ("u0_no_match", 7.0), ("u0_to_u1", 1.0)),
        ("", ("u0_no_match", 7.0), ("u0_no_match", 0.0)),
    ];
    for (props, by_code, by_comments) in cases {
        let (name, reward) = by_code;
        assert_eq!(
            first_step(&reference, props),
            (name.to_string(), reward),
            "reference {props:?}"
        );
        let (name, reward) = by_comments;
        assert_eq!(
            first_step(&commented, props),
            (name.to_string(), reward),
            "commented {props:?}"
        );
    }
    // The independent model agrees with the reference semantics.
    let model = ReferenceModel::parse(DUPLICATES);
    let walk = ["a", "c", "x", "b", "d", "cd", ""];
    assert_eq!(run(&reference, &walk), model.run(&walk));
}
