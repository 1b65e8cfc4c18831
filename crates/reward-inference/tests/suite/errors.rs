//! Each error, with its exact message.

use std::time::Duration;

use reward_inference::{Episode, Error, InferenceOptions, Step, infer};

use crate::common::{Mealy, Rng};

fn message(result: Result<reward_inference::Inferred, Error>) -> String {
    result
        .err()
        .map(|e| e.to_string())
        .unwrap_or_else(|| "no error".to_string())
}

fn default() -> InferenceOptions {
    InferenceOptions::default()
}

/// Every third `a` pays 1: three states.
fn period_three() -> Vec<Episode> {
    let rewards = [0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 0.0];
    vec![Episode::new(
        rewards.iter().map(|&r| Step::new(&["a"], r)).collect(),
    )]
}

#[test]
fn empty_input() {
    let none: [&str; 0] = [];
    assert_eq!(
        infer(&[], &["a"], &default()).err(),
        Some(Error::EmptyInput { episodes: 0 })
    );
    assert_eq!(
        message(infer(&[], &none, &default())),
        "no episodes given: nothing to infer a machine from"
    );
    assert_eq!(
        message(infer(&[Episode::default()], &["a"], &default())),
        "the one episode given has no step: nothing to infer a machine from"
    );
    assert_eq!(
        message(infer(
            &[Episode::default(), Episode::new(Vec::new())],
            &["a"],
            &default()
        )),
        "none of the 2 episodes given has a step: nothing to infer a machine from"
    );
}

#[test]
fn a_label_not_in_the_list() {
    let episodes = [
        Episode::new(vec![Step::new(&["a"], 0.0)]),
        Episode::new(vec![Step::new(&["b"], 0.0), Step::new(&["a", "c"], 0.0)]),
    ];
    let error = infer(&episodes, &["a", "b"], &default()).unwrap_err();
    assert_eq!(
        error,
        Error::UnknownLabel {
            episode: 1,
            step: 1,
            label: "c".to_string(),
            labels: vec!["a".to_string(), "b".to_string()]
        }
    );
    assert_eq!(
        error.to_string(),
        "episode 1, step 1: unknown label \"c\" (labels: \"a\", \"b\")"
    );
    let none: [&str; 0] = [];
    assert_eq!(
        message(infer(&episodes, &none, &default())),
        "episode 0, step 0: unknown label \"a\" (labels: none)"
    );
}

#[test]
fn bad_label_names() {
    let episodes = [Episode::new(vec![Step::new(&[], 0.0)])];
    assert_eq!(
        message(infer(&episodes, &["a", "b", "a"], &default())),
        "label \"a\" is listed twice (labels: \"a\", \"b\", \"a\")"
    );
    for bad in ["2x", "red bottom", "", "true", "steps_in_phase", "é"] {
        assert_eq!(
            message(infer(&episodes, &[bad], &default())),
            format!(
                "label \"{bad}\" cannot name a signal of a machine: a label name is an identifier (ASCII letters, \
                 digits, `_`, not starting with a digit) other than episode_step, steps_in_phase, true and false"
            )
        );
    }
    let many: Vec<String> = (0..65).map(|i| format!("l{i}")).collect();
    assert_eq!(
        message(infer(&episodes, &many, &default())),
        "65 labels given; at most 64 are supported (a label set is one 64-bit word)"
    );
}

#[test]
fn bad_steps() {
    let nan = [
        Episode::new(vec![Step::new(&[], 0.0)]),
        Episode::new(vec![Step::new(&[], 0.0), Step::new(&[], f64::NAN)]),
    ];
    assert_eq!(
        message(infer(&nan, &["a"], &default())),
        "episode 1, step 1: the reward NaN is not a finite number"
    );
    let early = [Episode::new(vec![
        Step::terminating(&[], 1.0),
        Step::new(&[], 0.0),
        Step::new(&[], 0.0),
    ])];
    assert_eq!(
        message(infer(&early, &["a"], &default())),
        "episode 0, step 0: the step is marked terminated but the episode goes on to 3 steps (only an \
         episode's last step can be terminated)"
    );
}

#[test]
fn inconsistent_episodes_are_named_with_the_step() {
    let a_b = |last: Step| Episode::new(vec![Step::new(&["a"], 0.0), Step::new(&["b"], 0.0), last]);
    // Different rewards on the same labels.
    let episodes = [
        Episode::new(vec![Step::new(&["b"], 0.0)]),
        a_b(Step::new(&[], 1.0)),
        Episode::new(vec![Step::new(&["a"], 0.0)]),
        a_b(Step::new(&[], 0.5)),
    ];
    let error = infer(&episodes, &["a", "b"], &default()).unwrap_err();
    assert_eq!(
        error,
        Error::Inconsistent {
            first: 1,
            second: 3,
            step: 2,
            first_reward: 1.0,
            second_reward: 0.5,
            first_terminated: false,
            second_terminated: false,
        }
    );
    assert_eq!(
        error.to_string(),
        "episodes 1 and 3 see the same labels from the start to step 2 but disagree there: reward 1 in \
         episode 1, 0.5 in episode 3"
    );
    // Terminated in one, not in the other (a recording that stops there).
    let episodes = [a_b(Step::new(&[], 1.0)), a_b(Step::terminating(&[], 1.0))];
    assert_eq!(
        message(infer(&episodes, &["a", "b"], &default())),
        "episodes 0 and 1 see the same labels from the start to step 2 but disagree there: episode 1 is \
         terminated on it and episode 0 is not"
    );
    // Terminated in one, going on in the other; and both differences at once.
    let episodes = [
        Episode::new(vec![Step::new(&["a"], 0.0), Step::terminating(&["b"], 1.0)]),
        a_b(Step::new(&[], 0.0)),
    ];
    assert_eq!(
        message(infer(&episodes, &["a", "b"], &default())),
        "episodes 0 and 1 see the same labels from the start to step 1 but disagree there: episode 0 is \
         terminated on it and episode 1 is not; reward 1 in episode 0, 0 in episode 1"
    );
}

#[test]
fn the_state_bound_says_the_largest_size_tried() {
    let options = InferenceOptions {
        max_states: 2,
        ..default()
    };
    assert_eq!(
        infer(&period_three(), &["a"], &options).err(),
        Some(Error::StateBound { max_states: 2 })
    );
    assert_eq!(
        message(infer(&period_three(), &["a"], &options)),
        "no machine of at most 2 states explains the episodes (every size from 1 to 2 is unsatisfiable); \
         raise the state bound"
    );
    let options = InferenceOptions {
        max_states: 1,
        ..default()
    };
    assert_eq!(
        message(infer(&period_three(), &["a"], &options)),
        "no machine of at most 1 state explains the episodes (1 state is unsatisfiable); raise the state bound"
    );
    assert_eq!(
        infer(&period_three(), &["a"], &default())
            .map(|i| i.states())
            .ok(),
        Some(3)
    );
}

#[test]
fn time_and_conflict_limits_say_the_size_tried() {
    let options = InferenceOptions {
        time_limit: Some(Duration::ZERO),
        ..default()
    };
    assert_eq!(
        message(infer(&period_three(), &["a"], &options)),
        "the time limit of 0 s ran out while trying 3 states (no machine of 1 to 2 states explains the \
         episodes)"
    );
    let options = InferenceOptions {
        time_limit: Some(Duration::from_secs(60)),
        ..default()
    };
    assert_eq!(
        infer(&period_three(), &["a"], &options).map(|i| i.states()).ok(),
        Some(3)
    );
    // A search that takes minutes (an 8-state sequence task with sparse rewards) stops soon after its
    // limit, inside the solver.
    let mut rng = Rng(8);
    let generator = Mealy::task(&mut rng, 8, 6);
    let episodes = generator.walks(&mut rng, 1000, 100);
    let options = InferenceOptions {
        time_limit: Some(Duration::from_secs(2)),
        ..default()
    };
    let start = std::time::Instant::now();
    let error = infer(&episodes, &generator.labels, &options).unwrap_err();
    assert!(
        start.elapsed() < Duration::from_secs(10),
        "stopped after {:?}",
        start.elapsed()
    );
    let Error::TimeLimit { limit, tried } = error else {
        panic!("{error:?}")
    };
    assert_eq!(limit, Duration::from_secs(2));
    assert!((1..8).contains(&tried), "{tried}");
    assert!(
        error
            .to_string()
            .starts_with("the time limit of 2 s ran out while trying "),
        "{error}"
    );

    // A budget that runs out in the first size whose search needs at least 2 conflicts: replaying the
    // (deterministic) unlimited search, every earlier size finishes within it. Without symmetry breaking,
    // so that the search needs conflicts at all (with it, unit propagation settles these sizes).
    let mut rng = Rng(5);
    let generator = Mealy::random(&mut rng, 6, 1, &[0.0, 0.0, 0.0, 1.0], 0.02);
    let episodes = generator.episodes(&mut rng, 40, 20);
    let base = InferenceOptions {
        symmetry_breaking: false,
        ..default()
    };
    let unlimited = infer(&episodes, &generator.labels, &base).unwrap();
    let attempts = unlimited.attempts();
    let k = attempts
        .iter()
        .position(|a| a.conflicts >= 2)
        .expect("a size that needs a search");
    let before: u64 = attempts[..k].iter().map(|a| a.conflicts).sum();
    let limit = before + 1;
    let options = InferenceOptions {
        conflict_limit: Some(limit),
        ..base.clone()
    };
    let error = infer(&episodes, &generator.labels, &options).unwrap_err();
    let tried = attempts[k].states;
    assert_eq!(error, Error::ConflictLimit { limit, tried });
    let proven = match tried {
        1 => String::new(),
        2 => " (no machine of 1 state explains the episodes)".to_string(),
        _ => format!(" (no machine of 1 to {} states explains the episodes)", tried - 1),
    };
    assert_eq!(
        error.to_string(),
        format!("the limit of {limit} solver conflicts ran out while trying {tried} states{proven}")
    );
    // With the whole budget it succeeds.
    let total: u64 = attempts.iter().map(|a| a.conflicts).sum();
    let options = InferenceOptions {
        conflict_limit: Some(total + 1),
        ..base
    };
    assert_eq!(
        infer(&episodes, &generator.labels, &options)
            .map(|i| i.states())
            .ok(),
        Some(unlimited.states())
    );
}

#[test]
fn options_out_of_range() {
    let episodes = period_three();
    let options = InferenceOptions {
        max_states: 0,
        ..default()
    };
    assert_eq!(
        message(infer(&episodes, &["a"], &options)),
        "invalid option: max_states is 0; a machine has at least 1 state"
    );
    for tolerance in [-1e-9, f64::NAN, f64::INFINITY] {
        let options = InferenceOptions {
            reward_tolerance: tolerance,
            ..default()
        };
        assert_eq!(
            message(infer(&episodes, &["a"], &options)),
            format!("invalid option: reward_tolerance is {tolerance}; it must be a finite number >= 0")
        );
    }
}
