//! Loading, warnings, the serde round trip, DOT, stateful helpers and the summary.

use reward_fsm::{BoundMachine, Machine, WarningKind};

use crate::common::{ENV_SIGNALS, SEED002, seed002};

fn load(src: &str) -> Machine {
    Machine::from_ron_str(src, "inline.ron").unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn prev_delta_and_ema_by_hand() {
    let machine = load(
        r#"Machine(
            signals: { "d": Number },
            initial: "only",
            phases: [Phase(name: "only", terms: [
                Term(name: "prev", expr: "prev(d)"),
                Term(name: "delta", expr: "delta(d)"),
                Term(name: "ema", expr: "ema(delta(d), 0.5)"),
                Term(name: "time", expr: "steps_in_phase * 100 + episode_step"),
            ])],
        )"#,
    );
    let mut bound = machine.bind(&["d"], 1.0).unwrap();
    let terms = |bound: &mut BoundMachine, d: f64| bound.step(&[d]).unwrap().terms.to_vec();
    // Plain reset: prev(d) = d, delta = 0, ema starts at its first value.
    assert_eq!(terms(&mut bound, 4.0), vec![4.0, 0.0, 0.0, 101.0]);
    // delta 6 - 4 = 2; ema 0 + 0.5 * (2 - 0) = 1
    assert_eq!(terms(&mut bound, 6.0), vec![4.0, 2.0, 1.0, 202.0]);
    // delta 5 - 6 = -1; ema 1 + 0.5 * (-1 - 1) = 0
    assert_eq!(terms(&mut bound, 5.0), vec![6.0, -1.0, 0.0, 303.0]);
    // reset_with: the first step compares with the reset signals.
    bound.reset_with(&[10.0]).unwrap();
    // delta 12 - 10 = 2; ema starts at the reset's delta (0): 0 + 0.5 * 2 = 1
    assert_eq!(terms(&mut bound, 12.0), vec![10.0, 2.0, 1.0, 101.0]);
}

#[test]
fn warnings_for_unreachable_phases_and_shadowed_rules() {
    let machine = load(
        r#"Machine(
    signals: { "x": Number },
    initial: "a",
    phases: [
        Phase(name: "a", transitions: [
            Transition(name: "always", to: "b", when: "true || x > 1"),
            Transition(name: "hidden", to: "c", when: "x > 2"),
            Transition(name: "never", to: "c", when: "x > 2 && false"),
        ]),
        Phase(name: "b"),
        Phase(name: "c"),
        Phase(name: "island"),
    ],
)"#,
    );
    let warnings: Vec<String> = machine.warnings().iter().map(ToString::to_string).collect();
    assert_eq!(
        warnings,
        vec![
            "inline.ron:7:30: phase \"a\", transition \"hidden\": warning: never fires: rule \"always\" before it always holds",
            "inline.ron:8:30: phase \"a\", transition \"never\": warning: never fires: rule \"always\" before it always holds",
            "inline.ron:8:30: phase \"a\", transition \"never\": warning: never fires: its guard is always false",
            "inline.ron:11:21: phase \"c\": warning: unreachable: no rule leads here from the initial phase \"a\"",
            "inline.ron:12:21: phase \"island\": warning: unreachable: no rule leads here from the initial phase \"a\"",
        ]
    );
    assert_eq!(machine.warnings()[0].kind(), WarningKind::ShadowedRule);
    assert_eq!(machine.warnings()[3].kind(), WarningKind::UnreachablePhase);
    assert_eq!(seed002().warnings(), &[]);
}

#[test]
fn serde_round_trip_gives_an_identical_machine() {
    let shipped = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/rewards");
    // Every shipped machine, in every folder (seed001/ and grasp/ too); a missing folder fails.
    let mut paths = Vec::new();
    let mut dirs = vec![shipped.clone()];
    while let Some(dir) = dirs.pop() {
        for entry in std::fs::read_dir(&dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display())) {
            let path = entry.unwrap().path();
            if path.is_dir() {
                dirs.push(path);
            } else if path.extension().is_some_and(|e| e == "ron") {
                paths.push(path);
            }
        }
    }
    paths.sort();
    let shipped_in = |folder: &str| {
        paths
            .iter()
            .filter(|p| p.parent().is_some_and(|d| d.ends_with(folder)))
            .count()
    };
    let counts = (shipped_in("rewards"), shipped_in("seed001"), shipped_in("grasp"));
    assert!(
        counts.0 >= 3 && counts.1 >= 4 && counts.2 >= 3,
        "the paper's 3 machines, seed 001's 4 and seed 000's 3, found {counts:?}: {paths:?}"
    );
    let mut sources = vec![SEED002.to_string()];
    sources.extend(paths.iter().map(|p| std::fs::read_to_string(p).unwrap()));
    for src in &sources {
        let machine = load(src);
        let text = machine.to_ron().unwrap();
        let again = Machine::from_ron_str(&text, "again.ron").unwrap();
        assert!(again == machine, "{text}");
        assert_eq!(again.to_ron().unwrap(), text);
        // Through serde's Deserialize too.
        let via_serde: Machine = ron::from_str(&text).unwrap();
        assert!(via_serde == machine);
        // The round trip keeps behaviour: same rewards on the same signals.
        let names: Vec<&str> = machine.signal_names().collect();
        let mut a = machine.bind(&names, 0.9).unwrap();
        let mut b = via_serde.bind(&names, 0.9).unwrap();
        for step in 0..30 {
            let values: Vec<f64> = (0..names.len())
                .map(|i| ((step * 7 + i * 3) % 11) as f64)
                .collect();
            let (ra, rb) = (
                a.step(&values).map(|o| o.reward),
                b.step(&values).map(|o| o.reward),
            );
            assert_eq!(ra, rb);
            if ra.is_err() {
                break;
            }
        }
    }
}

#[test]
fn seed002_as_dot() {
    insta::assert_snapshot!("seed002_dot", seed002().to_dot());
}

#[test]
fn summary_line() {
    assert_eq!(
        seed002().summary(),
        "seed002.ron: machine \"seed002_four_phases\" ok: 12 signals, 4 phases (initial \"centre\"), 8 terms, \
         3 transitions, 2 fallbacks, 2 terminals, shaping on, 0 warnings"
    );
    let one = load(r#"Machine(signals: {}, initial: "a", phases: [Phase(name: "a")])"#);
    assert_eq!(
        one.summary(),
        "inline.ron: machine ok: 0 signals, 1 phase (initial \"a\"), 0 terms, 0 transitions, 0 fallbacks, \
         0 terminals, shaping off, 0 warnings"
    );
}

#[test]
fn bound_machines_are_clone_and_send_and_clones_are_independent() {
    fn assert_send<T: Send + Clone>() {}
    assert_send::<BoundMachine>();
    assert_send::<Machine>();
    let mut a = seed002().bind(&ENV_SIGNALS, 0.9).unwrap();
    let mut values = vec![0.0; ENV_SIGNALS.len()];
    values[4] = 40.0; // red_center
    a.step(&values).unwrap();
    let mut b = a.clone();
    // Both take the dwell-2 transition on their next step; a clone carries the dwell count.
    let ta = a.step(&values).unwrap().transition.map(|t| t.name.to_string());
    let tb = std::thread::spawn(move || b.step(&values).unwrap().transition.map(|t| t.name.to_string()))
        .join()
        .unwrap();
    assert_eq!((ta.as_deref(), tb.as_deref()), (Some("centred"), Some("centred")));
}

#[test]
fn names_and_shared_components() {
    let machine = seed002();
    assert_eq!(
        machine.phase_names().collect::<Vec<_>>(),
        ["centre", "approach", "carry", "deliver"]
    );
    assert_eq!(
        machine.term_names(),
        [
            "centring",
            "oscillation",
            "collision",
            "forward",
            "closer",
            "holding",
            "curving",
            "goal_visible"
        ]
    );
    assert_eq!(
        machine.rule_names().collect::<Vec<_>>(),
        ["centred", "grabbed", "goal_seen", "object_lost", "goal_lost"]
    );
    assert_eq!(
        machine.terminal_names().collect::<Vec<_>>(),
        ["delivered", "time_limit"]
    );
    assert_eq!(
        (
            machine.num_phases(),
            machine.initial_phase(),
            machine.has_shaping()
        ),
        (4, 0, true)
    );
}

#[test]
fn the_format_reference_example_loads_without_warnings() {
    let format = include_str!("../../FORMAT.md");
    let start = format.find("```ron\n").unwrap() + "```ron\n".len();
    let end = start + format[start..].find("```").unwrap();
    let machine = Machine::from_ron_str(&format[start..end], "FORMAT.md").unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(machine.warnings(), &[]);
    assert_eq!(
        machine.phase_names().collect::<Vec<_>>(),
        ["centre", "approach", "carry", "deliver"]
    );
}

#[test]
fn an_overflowing_reward_is_an_error_naming_the_term_and_ends_the_episode() {
    let machine = load(
        r#"Machine(
            signals: { "x": Number },
            initial: "only",
            phases: [Phase(name: "only", terms: [Term(name: "fine", expr: "x"), Term(name: "cube", expr: "x * x * x")])],
        )"#,
    );
    let mut bound = machine.bind(&["x"], 1.0).unwrap();
    assert_eq!(bound.step(&[2.0]).unwrap().reward, 10.0);
    let error = bound.step(&[1e200]).unwrap_err();
    assert_eq!(
        error.to_string(),
        "the reward of term \"cube\" in phase \"only\" is not finite (inf)"
    );
    assert!(bound.has_ended());
    bound.reset();
    assert_eq!(bound.step(&[1.0]).unwrap().reward, 2.0);
}

#[test]
fn the_graph_lists_phases_rules_guards_and_terminals() {
    use reward_fsm::{RuleKind, TerminalKind};
    let machine = seed002();
    let graph = machine.graph();
    assert_eq!(graph.initial, 0);
    let phases: Vec<&str> = graph.phases.iter().map(|p| p.name).collect();
    assert_eq!(phases, ["centre", "approach", "carry", "deliver"]);
    let carry = &graph.phases[2];
    assert_eq!(carry.on_enter, 1.0);
    assert_eq!(
        carry.terms,
        [("holding", 0.1), ("curving", -0.1), ("collision", -1.0)]
    );
    assert!(!carry.has_potential && graph.phases[3].has_potential);
    assert_eq!(carry.automatic_potential, None);
    // Rules checked from carry, fallbacks first.
    let names: Vec<&str> = carry.rules.iter().map(|&r| graph.rules[r].name).collect();
    assert_eq!(names, ["object_lost", "goal_seen"]);
    let lost = &graph.rules[carry.rules[0]];
    assert_eq!(
        (lost.kind, lost.from, lost.to, lost.dwell, lost.bonus, lost.guard),
        (RuleKind::Fallback, &[2, 3][..], 0, 2, 0.0, "!block_in_pusher")
    );
    let grabbed = &graph.rules[graph.phases[1].rules[0]];
    assert_eq!(
        (
            grabbed.name,
            grabbed.kind,
            grabbed.to,
            grabbed.bonus,
            grabbed.guard
        ),
        (
            "grabbed",
            RuleKind::Transition,
            2,
            0.5,
            "red_bottom && block_in_pusher"
        )
    );
    // Terminals per phase: the time limit everywhere, "delivered" only in deliver, checked first there.
    let per_phase: Vec<Vec<&str>> = graph
        .phases
        .iter()
        .map(|p| p.terminals.iter().map(|&t| graph.terminals[t].name).collect())
        .collect();
    assert_eq!(
        per_phase,
        [
            vec!["time_limit"],
            vec!["time_limit"],
            vec!["time_limit"],
            vec!["delivered", "time_limit"]
        ]
    );
    let delivered = &graph.terminals[0];
    assert_eq!(
        (
            delivered.kind,
            delivered.guard,
            delivered.reward,
            delivered.phases
        ),
        (TerminalKind::Terminated, "delivered", 10.0, &[3][..])
    );
    assert!(graph.terminals[1].phases.is_empty());
}

#[test]
fn set_phase_starts_an_episode_in_a_given_phase() {
    use reward_fsm::StepError;
    let machine = seed002();
    let mut bound = machine.bind(&ENV_SIGNALS, 0.9).unwrap();
    let mut values = vec![0.0; ENV_SIGNALS.len()];
    let at = |name: &str| ENV_SIGNALS.iter().position(|n| *n == name).unwrap();
    values[at("target_distance")] = 2.0;
    values[at("block_in_pusher")] = 1.0;
    values[at("green_center")] = 10.0;
    bound.reset_with(&values).unwrap();
    // Into deliver: Phi(current) becomes its potential on the reset signals, -2.
    bound.set_phase(machine.phase_index("deliver").unwrap()).unwrap();
    assert_eq!(bound.phase_name(), "deliver");
    values[at("target_distance")] = 1.5;
    let outcome = bound.step(&values).unwrap();
    // goal_visible 0.01 * 10 + holding 0.1; shaping 0.9 * -1.5 - (-2) = 0.65; no on_enter paid.
    assert_eq!(outcome.phase, 3);
    assert!(
        (outcome.reward - (0.1 + 0.1 + 0.65)).abs() < 1e-12,
        "{}",
        outcome.reward
    );
    assert_eq!(outcome.bonus, 0.0);
    assert_eq!(
        bound.set_phase(4),
        Err(StepError::NoSuchPhase { phase: 4, phases: 4 })
    );
    values[at("delivered")] = 1.0;
    assert!(bound.step(&values).unwrap().terminated());
    assert!(matches!(bound.set_phase(0), Err(StepError::EpisodeOver { .. })));
}

#[test]
fn counterfactual_outcomes_name_the_rule_and_terminal_and_split_the_reward() {
    use reward_fsm::Counterfactual;
    let machine = seed002();
    let mut bound = machine.bind(&ENV_SIGNALS, 0.9).unwrap();
    let mut values = vec![0.0; ENV_SIGNALS.len()];
    let at = |name: &str| ENV_SIGNALS.iter().position(|n| *n == name).unwrap();
    bound.reset_with(&values).unwrap();
    values[at("red_bottom")] = 1.0;
    values[at("block_in_pusher")] = 1.0;
    values[at("green_center")] = 20.0;
    values[at("delivered")] = 1.0;
    values[at("collided")] = 1.0;
    let mut out = vec![Counterfactual::default(); 4];
    bound.evaluate_from_every_phase(&values, &mut out).unwrap();
    let terms = machine.term_names();
    let term = |name: &str| terms.iter().position(|n| n == name).unwrap();
    // From approach: forward 0, closer 0, collision -1; "grabbed" fires: bonus 0.5 + carry's on_enter 1.
    let approach = bound.counterfactual(1).unwrap();
    assert_eq!(
        approach.transition.map(|t| (t.name, t.from, t.to)),
        Some(("grabbed", 1, 2))
    );
    assert_eq!(approach.terms[term("collision")], -1.0);
    assert_eq!(approach.bonus, 1.5);
    assert!((approach.reward - 0.5).abs() < 1e-12);
    assert_eq!(
        out[1].rule,
        Some(machine.rule_names().position(|r| r == "grabbed").unwrap())
    );
    // From deliver: the "delivered" terminal, reward 10; Phi(next) = 0 after termination, Phi(current)
    // -target_distance on the reset signals = 0.
    let deliver = bound.counterfactual(3).unwrap();
    assert_eq!(deliver.termination.map(|t| t.reason), Some("delivered"));
    assert!(deliver.terminated() && !deliver.truncated());
    assert_eq!(deliver.transition, None);
    assert!((deliver.terms[term("goal_visible")] - 0.2).abs() < 1e-12);
    assert_eq!(deliver.terms[term("holding")], 0.1);
    assert_eq!(deliver.terminal_reward, 10.0);
    assert!((deliver.reward - (0.2 + 0.1 - 1.0 + 10.0)).abs() < 1e-12);
    let sum: f64 = deliver.terms.iter().sum();
    assert!(
        (deliver.reward - (sum + deliver.bonus + deliver.terminal_reward + deliver.shaping)).abs() < 1e-12
    );
    // The current phase's counterfactual is what step gives.
    let centre = bound.counterfactual(0).unwrap().reward;
    assert_eq!(bound.step(&values).unwrap().reward, centre);
    assert!(bound.counterfactual(4).is_err());
}

#[test]
fn the_one_hot_phase_in_f64_like_the_rewards() {
    let machine = seed002();
    let bound = machine.bind(&ENV_SIGNALS, 0.9).unwrap();
    let mut one_hot = [9.0f64; 4];
    bound.phase_one_hot(&mut one_hot).unwrap();
    assert_eq!(one_hot, [1.0, 0.0, 0.0, 0.0]);
    let mut wrong = [0.0f64; 3];
    assert!(bound.phase_one_hot(&mut wrong).is_err());
}

#[test]
fn counterfactuals_after_the_episode_ended_are_refused_like_a_step() {
    use reward_fsm::{Counterfactual, StepError};
    let machine = seed002();
    let mut bound = machine.bind(&ENV_SIGNALS, 0.9).unwrap();
    let mut values = vec![0.0; ENV_SIGNALS.len()];
    let at = |name: &str| ENV_SIGNALS.iter().position(|n| *n == name).unwrap();
    bound.reset_with(&values).unwrap();
    bound.set_phase(machine.phase_index("deliver").unwrap()).unwrap();
    values[at("delivered")] = 1.0;
    assert!(bound.step(&values).unwrap().terminated());

    let over = StepError::EpisodeOver {
        terminal: "delivered".into(),
    };
    assert_eq!(bound.step(&values).unwrap_err(), over);
    let mut out = vec![Counterfactual::new(7.0, 1, None); 4];
    assert_eq!(
        bound.evaluate_from_every_phase(&values, &mut out).unwrap_err(),
        over
    );
    assert_eq!(
        bound
            .evaluate_from_every_phase_ending(&values, true, &mut out)
            .unwrap_err(),
        over
    );
    assert_eq!(
        over.to_string(),
        "the episode has ended (terminal `delivered`): call reset before stepping again"
    );
    // Nothing was written, and the machine is as the terminal step left it.
    assert_eq!(out, vec![Counterfactual::new(7.0, 1, None); 4]);
    assert_eq!((bound.episode_step(), bound.has_ended()), (1, true));
    // The episode over takes precedence over a wrong buffer length, as a step's over its slice length.
    assert_eq!(
        bound
            .evaluate_from_every_phase(&values, &mut out[..2])
            .unwrap_err(),
        over
    );

    // After a reset both answer again.
    bound.reset();
    values[at("delivered")] = 0.0;
    bound.evaluate_from_every_phase(&values, &mut out).unwrap();
    assert_eq!(out[0].next_phase, 0);
    assert!(bound.step(&values).is_ok());
}
