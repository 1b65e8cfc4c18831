//! Recovery: random machines of 1 to 3 states over 2 labels give enough random episodes for the
//! inferred machine to be equivalent to the generator (the product of the two, searched over all label
//! sets, agrees on every reachable pair) with exactly as many states as the generator's minimal form.

use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed};
use reward_fsm::Machine;
use reward_inference::{InferenceOptions, infer};

use crate::common::{Entry, Mealy, Rng};

/// Searches the product of the generator and the inferred machine (stepped with reward-fsm from each
/// phase) from the initial pair over every label set; the first disagreement found, if any.
fn first_difference(generator: &Mealy, machine: &Machine) -> Option<String> {
    let mut bound = machine.bind(&generator.labels, 0.99).unwrap();
    let mut seen = vec![(0usize, 0usize)];
    let mut queue = vec![(0usize, 0usize)];
    while let Some((g, h)) = queue.pop() {
        for mask in 0..generator.label_sets() {
            let values: Vec<f64> = (0..generator.labels.len())
                .map(|i| if mask & (1 << i) != 0 { 1.0 } else { 0.0 })
                .collect();
            bound.reset();
            bound.set_phase(h).unwrap();
            let outcome = bound.step(&values).unwrap();
            let expected = generator.table[g][mask];
            if outcome.reward != expected.reward || outcome.terminated() != expected.terminated {
                return Some(format!(
                    "generator state {g}, inferred phase {h}, label set {mask:b}: generator ({}, {}), inferred ({}, {})",
                    expected.reward,
                    expected.terminated,
                    outcome.reward,
                    outcome.terminated()
                ));
            }
            let pair = (expected.target, outcome.next_phase);
            if !expected.terminated && !seen.contains(&pair) {
                seen.push(pair);
                queue.push(pair);
            }
        }
    }
    None
}

fn machine() -> impl Strategy<Value = Mealy> {
    (1usize..=3).prop_flat_map(|states| {
        let entry =
            (0..states, 0..2u8, prop::bool::weighted(0.1)).prop_map(|(target, reward, terminated)| Entry {
                target,
                reward: f64::from(reward),
                terminated,
            });
        prop::collection::vec(prop::collection::vec(entry, 4), states).prop_map(|table| Mealy {
            labels: vec!["a".to_string(), "b".to_string()],
            table,
        })
    })
}

proptest! {
    #![proptest_config(Config {
        cases: 48,
        rng_seed: RngSeed::Fixed(29),
        failure_persistence: None,
        ..Config::default()
    })]

    #[test]
    fn random_machines_are_recovered_from_their_episodes(generator in machine(), seed in any::<u64>()) {
        let mut rng = Rng(seed);
        let episodes = generator.episodes(&mut rng, 300, 12);
        let inferred = infer(&episodes, &generator.labels, &InferenceOptions::default()).unwrap();
        prop_assert_eq!(inferred.states(), generator.minimal_states());
        prop_assert!(inferred.states() <= generator.states());
        let difference = first_difference(&generator, inferred.machine());
        prop_assert!(difference.is_none(), "{}", difference.unwrap_or_default());
    }
}
