//! Property tests: random valid machines with random finite signals never fail or panic and give finite
//! rewards; potential-based shaping changes the discounted return by exactly the telescoped potential.
//!
//! Machines are built from a seed by a small generator (below), so a failing case is reproduced by its
//! seed; proptest picks the seeds, the signal streams and the discount.

use std::fmt::Write as _;

use proptest::prelude::*;
use reward_fsm::{Counterfactual, Machine};

/// A tiny deterministic generator (SplitMix64) for building machines from a seed.
struct Gen(u64);

impl Gen {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
    fn constant(&mut self) -> String {
        format!("{:.3}", (self.below(10_001) as f64 - 5000.0) / 1000.0)
    }
}

const NUMBERS: usize = 3;
const BOOLS: usize = 2;

fn number(g: &mut Gen, depth: usize) -> String {
    if depth == 0 || g.below(4) == 0 {
        return match g.below(5) {
            0 => g.constant(),
            1 => "steps_in_phase".into(),
            2 => "episode_step".into(),
            _ => format!("n{}", g.below(NUMBERS)),
        };
    }
    let d = depth - 1;
    match g.below(16) {
        0 => format!("({} + {})", number(g, d), number(g, d)),
        1 => format!("({} - {})", number(g, d), number(g, d)),
        2 => format!("({} * {})", number(g, d), number(g, d)),
        // A divisor that is never a constant (a constant zero divisor is a load error).
        3 => format!("({} / n{})", number(g, d), g.below(NUMBERS)),
        4 => format!("-{}", number(g, d)),
        5 => format!("abs({})", number(g, d)),
        6 => format!("min({}, {}, {})", number(g, d), number(g, d), number(g, d)),
        7 => format!("max({}, {})", number(g, d), number(g, d)),
        8 => format!("clamp({}, -1, 2.5)", number(g, d)),
        9 => format!("band({}, -3, {})", number(g, d), g.below(5)),
        10 => format!("if({}, {}, {})", boolean(g, d), number(g, d), number(g, d)),
        11 => format!("num({})", boolean(g, d)),
        12 => format!("prev({})", number(g, d)),
        13 => format!("delta({})", number(g, d)),
        14 => format!("ema({}, 0.{})", number(g, d), 1 + g.below(9)),
        _ => format!("product({}, {})", number(g, d), number(g, d)),
    }
}

fn boolean(g: &mut Gen, depth: usize) -> String {
    if depth == 0 || g.below(3) == 0 {
        return format!("b{}", g.below(BOOLS));
    }
    let d = depth - 1;
    match g.below(7) {
        0 => format!("({} < {})", number(g, d), number(g, d)),
        1 => format!("({} >= {})", number(g, d), number(g, d)),
        2 => format!("!{}", boolean(g, d)),
        3 => format!("({} && {})", boolean(g, d), boolean(g, d)),
        4 => format!("({} || {})", boolean(g, d), boolean(g, d)),
        5 => format!("({} == {})", boolean(g, d), boolean(g, d)),
        _ => format!("prev({})", boolean(g, d)),
    }
}

/// A random valid machine. With `potentials`, phase p has the potential `c_p * n0 + d_p` (the test
/// computes it independently); without, the same machine has none.
struct Random {
    text_shaped: String,
    text_plain: String,
    /// (c_p, d_p) per phase.
    potentials: Vec<(f64, f64)>,
}

fn random_machine(seed: u64) -> Random {
    let mut g = Gen(seed);
    let phases = 1 + g.below(4);
    let mut potentials = Vec::new();
    let mut shaped = String::new();
    let mut plain = String::new();
    let mut header = String::from("Machine(\n  signals: {");
    for i in 0..NUMBERS {
        let _ = write!(header, " \"n{i}\": Number,");
    }
    for i in 0..BOOLS {
        let _ = write!(header, " \"b{i}\": Bool,");
    }
    header.push_str(" },\n  initial: \"p0\",\n  phases: [\n");
    shaped.push_str(&header);
    plain.push_str(&header);
    for p in 0..phases {
        let mut body = format!(
            "    Phase(\n      name: \"p{p}\",\n      on_enter: {},\n      terms: [",
            g.constant()
        );
        for t in 0..g.below(4) {
            // Shared component names across phases ("t0".."t2").
            let _ = write!(
                body,
                "Term(name: \"t{t}\", weight: {}, expr: \"{}\"), ",
                g.constant(),
                number(&mut g, 3)
            );
        }
        if g.below(3) == 0 {
            let _ = write!(
                body,
                "Term(name: \"flag\", weight: {}, expr: \"{}\"), ",
                g.constant(),
                boolean(&mut g, 2)
            );
        }
        body.push_str("],\n      transitions: [");
        if phases > 1 {
            for k in 0..g.below(3) {
                let mut to = g.below(phases);
                if to == p {
                    to = (to + 1) % phases;
                }
                let _ = write!(
                    body,
                    "Transition(name: \"p{p}_r{k}\", to: \"p{to}\", when: \"{}\", dwell: {}, bonus: {}), ",
                    boolean(&mut g, 3),
                    1 + g.below(3),
                    g.constant()
                );
            }
        }
        body.push_str("],\n");
        let (c, d) = (
            (g.below(21) as f64 - 10.0) / 4.0,
            (g.below(21) as f64 - 10.0) / 4.0,
        );
        potentials.push((c, d));
        shaped.push_str(&body);
        let _ = writeln!(shaped, "      potential: \"{c} * n0 + {d}\",");
        plain.push_str(&body);
        shaped.push_str("    ),\n");
        plain.push_str("    ),\n");
    }
    let mut tail = String::from("  ],\n  fallbacks: [");
    if phases > 1 {
        for k in 0..g.below(3) {
            let to = g.below(phases);
            let from: Vec<String> = (0..phases)
                .filter(|&q| q != to && g.below(2) == 0)
                .map(|q| format!("\"p{q}\""))
                .collect();
            if !from.is_empty() {
                let _ = write!(
                    tail,
                    "Fallback(name: \"fb{k}\", from: [{}], to: \"p{to}\", when: \"{}\", dwell: {}), ",
                    from.join(", "),
                    boolean(&mut g, 2),
                    1 + g.below(2)
                );
            }
        }
    }
    tail.push_str("],\n  terminals: [");
    for k in 0..g.below(3) {
        let kind = if g.below(2) == 0 {
            "Terminated"
        } else {
            "Truncated"
        };
        let phases_field = if g.below(2) == 0 {
            String::new()
        } else {
            format!(", phases: [\"p{}\"]", g.below(phases))
        };
        let _ = write!(
            tail,
            "Terminal(name: \"end{k}\", kind: {kind}, when: \"{} && episode_step > 5\", reward: {}{phases_field}), ",
            boolean(&mut g, 2),
            g.constant()
        );
    }
    tail.push_str("],\n)\n");
    shaped.push_str(&tail);
    plain.push_str(&tail);
    Random {
        text_shaped: shaped,
        text_plain: plain,
        potentials,
    }
}

const NAMES: [&str; 6] = ["b1", "extra", "n2", "n0", "b0", "n1"];

fn signal_rows() -> impl Strategy<Value = Vec<[f64; 6]>> {
    let value = prop_oneof![-100.0..100.0f64, Just(0.0), (0u8..2).prop_map(f64::from)];
    prop::collection::vec(
        [
            value.clone(),
            value.clone(),
            value.clone(),
            value.clone(),
            value.clone(),
            value,
        ],
        1..60,
    )
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, ..ProptestConfig::default() })]

    #[test]
    fn random_machines_give_finite_rewards(seed in any::<u64>(), rows in signal_rows(), gamma in 0.0..=1.0f64) {
        let random = random_machine(seed);
        let machine = Machine::from_ron_str(&random.text_shaped, "random.ron")
            .map_err(|e| TestCaseError::fail(format!("{e}\n{}", random.text_shaped)))?;
        // The serde round trip gives an identical machine.
        let again = Machine::from_ron_str(&machine.to_ron().unwrap(), "again.ron").unwrap();
        prop_assert!(again == machine);
        let mut bound = machine.bind(&NAMES, gamma).unwrap();
        let _ = machine.to_dot();
        let mut counterfactuals = vec![Counterfactual::default(); machine.num_phases()];
        for row in &rows {
            bound.evaluate_from_every_phase(row, &mut counterfactuals).unwrap();
            let current = counterfactuals[bound.phase()];
            prop_assert!(counterfactuals.iter().all(|c| c.reward.is_finite()));
            let outcome = bound.step(row).map_err(|e| TestCaseError::fail(e.to_string()))?;
            prop_assert!(outcome.reward.is_finite());
            prop_assert!(outcome.terms.iter().all(|t| t.is_finite()));
            // From the current phase, the counterfactual is the step itself.
            prop_assert!((current.reward - outcome.reward).abs() <= 1e-9 * (1.0 + outcome.reward.abs()),
                "counterfactual {} vs step {}", current.reward, outcome.reward);
            prop_assert_eq!(current.next_phase, outcome.next_phase);
            prop_assert_eq!(current.termination, outcome.termination.map(|t| t.kind));
            if outcome.termination.is_some() {
                bound.reset();
            }
        }
    }

    #[test]
    fn shaping_changes_the_return_by_the_telescoped_potential(
        seed in any::<u64>(),
        rows in signal_rows(),
        start in [-100.0..100.0f64, -100.0..100.0f64, -100.0..100.0f64, -100.0..100.0f64, -100.0..100.0f64, -100.0..100.0f64],
        gamma in 0.0..=1.0f64,
    ) {
        let random = random_machine(seed);
        let shaped = Machine::from_ron_str(&random.text_shaped, "shaped.ron").unwrap();
        let plain = Machine::from_ron_str(&random.text_plain, "plain.ron").unwrap();
        let mut shaped = shaped.bind(&NAMES, gamma).unwrap();
        let mut plain = plain.bind(&NAMES, gamma).unwrap();
        shaped.reset_with(&start).unwrap();
        plain.reset_with(&start).unwrap();
        let phi = |phase: usize, row: &[f64]| random.potentials[phase].0 * row[3] + random.potentials[phase].1;

        let (mut shaped_return, mut plain_return, mut discount) = (0.0, 0.0, 1.0);
        let mut last = (0usize, start.to_vec(), false);
        for row in &rows {
            let a = shaped.step(row).unwrap();
            let (reward_a, next_a, terminated) = (a.reward, a.next_phase, a.terminated());
            let b = plain.step(row).unwrap();
            // Potentials never change the phases.
            prop_assert_eq!(next_a, b.next_phase);
            shaped_return += discount * reward_a;
            plain_return += discount * b.reward;
            discount *= gamma;
            let ended = b.termination.is_some();
            last = (next_a, row.to_vec(), terminated);
            if ended {
                break;
            }
        }
        // gamma^T Phi(s_T) - Phi(s_0), with Phi(s_T) = 0 after a termination (not after a truncation).
        let phi_end = if last.2 { 0.0 } else { phi(last.0, &last.1) };
        let telescoped = discount * phi_end - phi(0, &start);
        let difference = shaped_return - plain_return;
        let scale = 1.0 + shaped_return.abs() + plain_return.abs() + telescoped.abs();
        prop_assert!((difference - telescoped).abs() <= 1e-9 * scale,
            "shaped - plain = {difference}, telescoped = {telescoped}");
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 500, ..ProptestConfig::default() })]

    /// Arbitrary text never panics the loader.
    #[test]
    fn arbitrary_text_never_panics(text in "\\PC{0,300}") {
        let _ = Machine::from_ron_str(&text, "fuzz.ron");
    }

    /// Nor does a valid machine with a few characters deleted, replaced or inserted.
    #[test]
    fn mutated_machines_never_panic(
        edits in prop::collection::vec((any::<prop::sample::Index>(), 0u8..3, prop::char::range(' ', '~')), 1..4),
    ) {
        let mut text: Vec<char> = crate::common::SEED002.chars().collect();
        for (at, how, c) in edits {
            let i = at.index(text.len());
            match how {
                0 => { text.remove(i); }
                1 => text[i] = c,
                _ => text.insert(i, c),
            }
        }
        let text: String = text.into_iter().collect();
        if let Ok(machine) = Machine::from_ron_str(&text, "mutated.ron") {
            let _ = machine.to_dot();
            let names: Vec<&str> = machine.signal_names().collect();
            let mut bound = machine.bind(&names, 0.5).unwrap();
            for step in 0..20 {
                let values: Vec<f64> = (0..names.len()).map(|i| ((step + i) % 5) as f64 * 10.0).collect();
                if bound.step(&values).is_err() {
                    break;
                }
            }
        }
    }
}
