//! Consistency: the inferred machine, traced with reward-fsm's `BoundMachine`, reproduces every step's
//! reward and termination of every training episode (and so does its reference-format text).

use reward_fsm::{ImportOptions, Machine};
use reward_inference::{Episode, Error, InferenceOptions, Step, infer};

use crate::common::{Entry, Mealy, Rng, recorded, trace};

/// Asserts that `machine` reproduces every episode exactly.
fn assert_explains(machine: &Machine, labels: &[String], episodes: &[Episode], what: &str) {
    for (i, episode) in episodes.iter().enumerate() {
        assert_eq!(
            trace(machine, labels, episode),
            recorded(episode),
            "{what}: episode {i}"
        );
    }
}

/// The office world's task 4 of the reference (visit a, b, c, d in order, d pays 1; a decoration n ends
/// the episode), with one label or none on each step, as in a grid world.
fn office_t4() -> Mealy {
    let labels: Vec<String> = ["a", "b", "c", "d", "n"].iter().map(|s| s.to_string()).collect();
    let n_bit = 1 << 4;
    let table = (0..4)
        .map(|p| {
            (0..32usize)
                .map(|mask| {
                    if mask & n_bit != 0 {
                        Entry {
                            target: p,
                            reward: 0.0,
                            terminated: true,
                        }
                    } else if mask & (1 << p) != 0 {
                        Entry {
                            target: p + 1,
                            reward: if p == 3 { 1.0 } else { 0.0 },
                            terminated: p == 3,
                        }
                    } else {
                        Entry {
                            target: p,
                            reward: 0.0,
                            terminated: false,
                        }
                    }
                })
                .collect()
        })
        .collect();
    Mealy { labels, table }
}

/// Random walks of a grid world: most steps see no label, some one.
fn grid_masks(rng: &mut Rng, len: usize, labels: usize) -> Vec<usize> {
    (0..len)
        .map(|_| {
            if rng.chance(0.6) {
                0
            } else {
                1 << rng.below(labels)
            }
        })
        .collect()
}

#[test]
fn office_task_4_is_reproduced_step_by_step_and_has_its_four_states() {
    let generator = office_t4();
    let mut rng = Rng(4);
    let mut episodes = Vec::new();
    for _ in 0..150 {
        let len = 5 + rng.below(40);
        // A walk that avoids n most of the time, so that the later states are reached.
        let masks: Vec<usize> = grid_masks(&mut rng, len, 5)
            .into_iter()
            .map(|m| if m == 1 << 4 && rng.chance(0.8) { 0 } else { m })
            .collect();
        episodes.push(generator.episode(&masks));
    }
    // Walks that go a, b, c, d in order, so that the last transition is seen.
    for k in 0..20 {
        let mut masks = vec![0; k % 3];
        masks.extend([1, 0, 2, 4, 0, 8]);
        episodes.push(generator.episode(&masks));
    }
    let inferred = infer(&episodes, &generator.labels, &InferenceOptions::default()).unwrap();
    assert_eq!(inferred.states(), 4);
    assert_explains(inferred.machine(), &generator.labels, &episodes, "RON machine");
    // Ending on d (paying 1) and on n (paying 0) from the last state is beyond the reference's format.
    assert_eq!(
        inferred.to_reference_text().unwrap_err().to_string(),
        "the machine cannot be written in the reference's text format: state 3 ends the episode with two \
         rewards, 1.0 and 0.0 (the reference keeps one reward per pair of states, and a state's transitions \
         into terminal states are one pair)"
    );
}

#[test]
fn office_task_4_without_decorations_is_reproduced_by_its_reference_text() {
    let generator = office_t4();
    let mut rng = Rng(44);
    let mut episodes = Vec::new();
    for k in 0..120 {
        let len = 5 + rng.below(40);
        let mut masks: Vec<usize> = grid_masks(&mut rng, len, 4);
        if k % 6 == 0 {
            masks.extend([1, 0, 2, 4, 0, 8]);
        }
        episodes.push(generator.episode(&masks));
    }
    let labels = &generator.labels[..4];
    let inferred = infer(&episodes, labels, &InferenceOptions::default()).unwrap();
    assert_eq!(inferred.states(), 4);
    assert_explains(inferred.machine(), labels, &episodes, "RON machine");
    let text = inferred.to_reference_text().unwrap();
    let from_text = Machine::from_reference_str(&text, "t4.txt", &ImportOptions::default()).unwrap();
    assert_explains(&from_text, labels, &episodes, "reference text");
}

#[test]
fn random_machines_episodes_are_reproduced_by_ron_and_text() {
    let mut rng = Rng(7);
    for case in 0..30 {
        let states = 1 + rng.below(4);
        let labels = 1 + rng.below(3);
        let rewards: &[f64] = if case % 2 == 0 {
            &[0.0, 1.0]
        } else {
            &[0.0, -0.1, 2.5]
        };
        let generator = Mealy::random(&mut rng, states, labels, rewards, 0.1);
        let episodes = generator.episodes(&mut rng, 30, 10);
        let inferred = infer(&episodes, &generator.labels, &InferenceOptions::default()).unwrap();
        assert!(inferred.states() <= generator.minimal_states(), "case {case}");
        assert_explains(
            inferred.machine(),
            &generator.labels,
            &episodes,
            &format!("case {case}"),
        );
        // The text, where the format can say it, steps the same way.
        if let Ok(text) = inferred.to_reference_text() {
            let machine = Machine::from_reference_str(&text, "case.txt", &ImportOptions::default()).unwrap();
            assert_explains(
                &machine,
                &generator.labels,
                &episodes,
                &format!("case {case}, text"),
            );
        }
    }
}

#[test]
fn rewards_within_the_tolerance_are_one_symbol_and_paid_as_the_smallest() {
    let labels = ["a"];
    let episodes = vec![
        Episode::new(vec![Step::new(&["a"], 1.0 + 4e-10), Step::new(&[], 0.0)]),
        Episode::new(vec![Step::new(&["a"], 1.0), Step::new(&["a"], 2e-10)]),
        Episode::new(vec![Step::new(&["a"], 1.0 + 8e-10)]),
    ];
    let inferred = infer(&episodes, &labels, &InferenceOptions::default()).unwrap();
    // Two states: the first a pays 1 (the group of 1, 1 + 4e-10 and 1 + 8e-10), later ones 0 (the
    // group of 0 and 2e-10).
    assert_eq!(inferred.states(), 2);
    let labels: Vec<String> = labels.iter().map(|s| s.to_string()).collect();
    let traced: Vec<Vec<(f64, bool)>> = episodes
        .iter()
        .map(|e| trace(inferred.machine(), &labels, e))
        .collect();
    assert_eq!(
        traced,
        [
            vec![(1.0, false), (0.0, false)],
            vec![(1.0, false), (0.0, false)],
            vec![(1.0, false)]
        ]
    );
    // With exact comparison the first steps disagree.
    let exact = InferenceOptions {
        reward_tolerance: 0.0,
        ..Default::default()
    };
    assert!(matches!(
        infer(&episodes, &labels, &exact),
        Err(reward_inference::Error::Inconsistent {
            first: 0,
            second: 1,
            step: 0,
            ..
        })
    ));
}

#[test]
fn staying_on_the_empty_label_set_rules_out_counting_empty_steps() {
    // The second of two steps without a label pays 1 and ends the episode: only a machine that
    // counts empty steps explains it.
    let counting = vec![Episode::new(vec![
        Step::new(&[], 0.0),
        Step::terminating(&[], 1.0),
    ])];
    let free = infer(&counting, &["a"], &InferenceOptions::default()).unwrap();
    assert_eq!(free.states(), 2);
    let staying = InferenceOptions {
        stay_on_empty: true,
        max_states: 4,
        ..InferenceOptions::default()
    };
    assert!(matches!(
        infer(&counting, &["a"], &staying),
        Err(Error::StateBound { max_states: 4 })
    ));
    // A sequence task stays on the empty set: the restriction finds it, as small, and consistent.
    let mut rng = Rng(12);
    let task = Mealy::task(&mut rng, 4, 4);
    let episodes = task.walks(&mut rng, 400, 40);
    let inferred = infer(&episodes, &task.labels, &staying).unwrap();
    assert_eq!(inferred.states(), task.minimal_states());
    assert_explains(inferred.machine(), &task.labels, &episodes, "stay on empty");
}
