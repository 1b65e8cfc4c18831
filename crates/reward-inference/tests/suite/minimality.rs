//! Minimality: on small random trace sets (1 or 2 labels, 1 or 2 reward values), the size SAT finds
//! equals the smallest size of any machine that explains the traces, found by trying every machine of
//! up to 3 states.

use reward_inference::{Episode, Error, InferenceOptions, infer};

use crate::common::{Mealy, Rng};

/// The smallest number of states (up to `max`) of a machine that explains the episodes, by trying
/// every transition table over the label sets that occur (the outputs of a table are then forced: the
/// first step through a transition fixes it, and any later disagreement rejects the table). Label
/// sets that never occur cannot matter, so this covers every machine of up to `max` states.
fn brute_force(episodes: &[Episode], labels: &[String], max: usize) -> Option<usize> {
    let mask = |names: &[String]| -> usize {
        (0..labels.len())
            .filter(|&i| names.contains(&labels[i]))
            .map(|i| 1 << i)
            .sum()
    };
    let mut sets: Vec<usize> = episodes
        .iter()
        .flat_map(|e| e.steps.iter().map(|s| mask(&s.labels)))
        .collect();
    sets.sort_unstable();
    sets.dedup();
    let runs: Vec<Vec<(usize, u64, bool)>> = episodes
        .iter()
        .map(|e| {
            e.steps
                .iter()
                .map(|s| {
                    (
                        sets.binary_search(&mask(&s.labels)).unwrap(),
                        s.reward.to_bits(),
                        s.terminated,
                    )
                })
                .collect()
        })
        .collect();
    let k = sets.len();
    for n in 1..=max {
        let cells = n * k;
        let mut targets = vec![0usize; cells];
        let mut outputs: Vec<Option<(u64, bool)>> = vec![None; cells];
        loop {
            outputs.iter_mut().for_each(|o| *o = None);
            let explains = runs.iter().all(|run| {
                let mut p = 0;
                run.iter().all(|&(s, reward, terminated)| {
                    let cell = p * k + s;
                    let ok = match outputs[cell] {
                        Some(o) => o == (reward, terminated),
                        None => {
                            outputs[cell] = Some((reward, terminated));
                            true
                        }
                    };
                    p = targets[cell];
                    ok
                })
            });
            if explains {
                return Some(n);
            }
            // The next table, as an odometer in base n.
            let Some(i) = targets.iter().position(|&t| t + 1 < n) else {
                break;
            };
            targets[i] += 1;
            targets[..i].iter_mut().for_each(|t| *t = 0);
        }
    }
    None
}

#[test]
fn sat_size_equals_the_smallest_brute_force_size() {
    let mut rng = Rng(2029);
    let mut seen = [0usize; 5]; // minimal sizes 1, 2, 3; none within 3; inconsistent
    for case in 0..70 {
        let labels = 1 + rng.below(2);
        let rewards: &[f64] = if rng.chance(0.2) { &[0.0] } else { &[0.0, 1.0] };
        let episodes = if case < 55 {
            // From a random machine of up to 4 states: consistent, of any minimal size.
            let states = 1 + rng.below(4);
            let generator = Mealy::random(&mut rng, states, labels, rewards, 0.15);
            let count = 3 + rng.below(6);
            generator.episodes(&mut rng, count, 6)
        } else {
            // Random traces: rewards and endings drawn per step, often inconsistent.
            let generator = Mealy::random(&mut rng, 1, labels, rewards, 0.0);
            (0..2 + rng.below(4))
                .map(|_| {
                    let len = 1 + rng.below(4);
                    let mut episode = generator.episode(&vec![0; len]);
                    for step in &mut episode.steps {
                        let mask = rng.below(1 << labels);
                        step.labels = generator.names(mask);
                        step.reward = rewards[rng.below(rewards.len())];
                    }
                    if let Some(last) = episode.steps.last_mut() {
                        last.terminated = rng.chance(0.3);
                    }
                    episode
                })
                .collect()
        };
        let names: Vec<String> = (0..labels)
            .map(|i| ((b'a' + i as u8) as char).to_string())
            .collect();
        let expected = brute_force(&episodes, &names, 3);
        for symmetry_breaking in [true, false] {
            let options = InferenceOptions {
                max_states: 3,
                symmetry_breaking,
                ..Default::default()
            };
            let what = format!("case {case}, symmetry breaking {symmetry_breaking}: {episodes:?}");
            match (infer(&episodes, &names, &options), expected) {
                (Ok(inferred), Some(n)) => {
                    assert_eq!(inferred.states(), n, "{what}");
                    if symmetry_breaking {
                        seen[n - 1] += 1;
                    }
                }
                (Err(Error::StateBound { max_states: 3 }), None) => seen[3] += usize::from(symmetry_breaking),
                (Err(Error::Inconsistent { .. }), None) => seen[4] += usize::from(symmetry_breaking),
                (result, expected) => panic!("{what}: SAT gives {result:?}, brute force {expected:?}"),
            }
        }
    }
    // The cases cover every outcome.
    assert!(
        seen.iter().all(|&count| count > 0),
        "outcomes (sizes 1, 2, 3, none, inconsistent): {seen:?}"
    );
}
