//! The machine as RON and as the reference's text format, what label sets never seen do, and the
//! record of the sizes tried.

use reward_fsm::{ImportOptions, Machine};
use reward_inference::{Episode, Error, InferenceOptions, Step, infer};

use crate::common::trace;

fn names(labels: &[&str]) -> Vec<String> {
    labels.iter().map(|s| s.to_string()).collect()
}

/// "a, then b, pays `prize`", with a cost on every step that does not end the episode: episodes from
/// which the crate's example infers that machine.
fn a_then_b(a: &str, b: &str, cost: f64, prize: f64) -> Vec<Episode> {
    let (a, b, none): (&[&str], &[&str], &[&str]) = (&[a], &[b], &[]);
    let go = |labels| Step::new(labels, cost);
    let end = Step::terminating(b, prize);
    vec![
        vec![go(a), end.clone()],
        vec![go(b), go(a), end.clone()],
        vec![go(none), go(a), go(none), end.clone()],
        vec![go(a), go(a), end],
        vec![go(b), go(b), go(none)],
        vec![go(none), go(b)],
    ]
    .into_iter()
    .map(Episode::new)
    .collect()
}

fn a_then_b_with_cost() -> Vec<Episode> {
    a_then_b("a", "b", -0.1, 1.0)
}

#[test]
fn the_ron_is_readable_and_loads_into_the_same_machine() {
    let inferred = infer(&a_then_b_with_cost(), &["a", "b"], &InferenceOptions::default()).unwrap();
    assert_eq!(inferred.states(), 2);
    assert_eq!(
        inferred.to_ron(),
        r#"// A minimal reward machine inferred from labelled episodes (reward-inference).
// A label set the episodes never read in a phase stays there and pays the reward of the
// phase's other self-loops when they all pay the same, else 0.
Machine(
    name: "inferred",
    signals: {"a": Bool, "b": Bool},
    initial: "u0",
    phases: [
        Phase(
            name: "u0",
            terms: [
                Term(name: "self_loop", weight: -0.1, expr: "!a || (a && b)"),
            ],
            transitions: [
                Transition(name: "u0_to_u1", to: "u1", when: "a && !b", bonus: -0.1),
            ],
        ),
        Phase(
            name: "u1",
            terms: [
                Term(name: "self_loop", weight: -0.1, expr: "(!a && !b) || a"),
            ],
        ),
    ],
    terminals: [
        Terminal(name: "u1_to_u2", kind: Terminated, when: "!a && b", reward: 1.0, phases: ["u1"]),
    ],
)
"#
    );
    let loaded = Machine::from_ron_str(inferred.to_ron(), "inferred.ron").unwrap();
    assert_eq!(&loaded, inferred.machine());
    assert!(inferred.machine().warnings().is_empty());
}

#[test]
fn a_label_set_never_seen_stays_and_pays_the_states_self_loop_reward() {
    let inferred = infer(&a_then_b_with_cost(), &["a", "b"], &InferenceOptions::default()).unwrap();
    let labels = names(&["a", "b"]);
    // {a, b} never occurs: it stays, paying the step cost, in both states; so does {a} in u1.
    let episode = Episode::new(vec![
        Step::new(&["a", "b"], 0.0),
        Step::new(&["a"], 0.0),
        Step::new(&["a", "b"], 0.0),
        Step::new(&["a"], 0.0),
        Step::new(&["b"], 0.0),
    ]);
    assert_eq!(
        trace(inferred.machine(), &labels, &episode),
        [
            (-0.1, false),
            (-0.1, false),
            (-0.1, false),
            (-0.1, false),
            (1.0, true)
        ]
    );
    // The reference text says the same.
    let text = inferred.to_reference_text().unwrap();
    assert_eq!(
        text,
        "0 # initial state\n[2] # terminal state\n\
         (0,1,'a&!b',ConstantRewardFunction(-0.1))\n\
         (0,0,'!a|a&b',ConstantRewardFunction(-0.1))\n\
         (1,2,'!a&b',ConstantRewardFunction(1.0))\n\
         (1,1,'!a&!b|a',ConstantRewardFunction(-0.1))\n"
    );
    let from_text = Machine::from_reference_str(&text, "t.txt", &ImportOptions::default()).unwrap();
    assert_eq!(
        trace(&from_text, &labels, &episode),
        trace(inferred.machine(), &labels, &episode)
    );
}

#[test]
fn two_self_loop_rewards_are_ron_only_and_unseen_sets_then_pay_0() {
    // One state: a pays 1, b pays 2, nothing pays 0.
    let episodes = vec![Episode::new(vec![
        Step::new(&["a"], 1.0),
        Step::new(&["b"], 2.0),
        Step::new(&[], 0.0),
    ])];
    let inferred = infer(&episodes, &["a", "b"], &InferenceOptions::default()).unwrap();
    assert_eq!(inferred.states(), 1);
    assert!(
        inferred
            .to_ron()
            .contains(r#"Term(name: "self_loop", weight: 1.0, expr: "a && !b")"#)
    );
    assert!(
        inferred
            .to_ron()
            .contains(r#"Term(name: "self_loop_2", weight: 2.0, expr: "!a && b")"#)
    );
    let labels = names(&["a", "b"]);
    let unseen = Episode::new(vec![Step::new(&["a", "b"], 0.0), Step::new(&["b"], 0.0)]);
    assert_eq!(
        trace(inferred.machine(), &labels, &unseen),
        [(0.0, false), (2.0, false)]
    );
    assert_eq!(
        inferred.to_reference_text().unwrap_err(),
        Error::NotReferenceFormat {
            reason:
                "state 0 stays in itself with two rewards, 0.0 and 1.0 (the reference keeps one reward per \
                     pair of states)"
                    .to_string()
        }
    );
    // Two rewards on one move.
    let episodes = vec![
        Episode::new(vec![
            Step::new(&["a"], 1.0),
            Step::new(&["a"], 0.0),
            Step::new(&["a"], 0.0),
        ]),
        Episode::new(vec![
            Step::new(&["b"], 2.0),
            Step::new(&["a"], 0.0),
            Step::new(&["a"], 0.0),
        ]),
    ];
    let inferred = infer(&episodes, &["a", "b"], &InferenceOptions::default()).unwrap();
    assert_eq!(inferred.states(), 2);
    assert_eq!(
        inferred.to_reference_text().unwrap_err().to_string(),
        "the machine cannot be written in the reference's text format: state 0 moves to state 1 with two \
         rewards, 1.0 and 2.0 (the reference keeps one reward per pair of states)"
    );
}

#[test]
fn long_label_names_are_ron_only() {
    let labels = ["object_held", "goal_seen"];
    let episodes = a_then_b("object_held", "goal_seen", 0.0, 10.0);
    let inferred = infer(&episodes, &labels, &InferenceOptions::default()).unwrap();
    assert_eq!(inferred.states(), 2);
    let episode = Episode::new(vec![
        Step::new(&["goal_seen"], 0.0),
        Step::new(&["object_held"], 0.0),
        Step::new(&[], 0.0),
        Step::new(&["goal_seen"], 0.0),
    ]);
    assert_eq!(
        trace(inferred.machine(), &names(&labels), &episode),
        [(0.0, false), (0.0, false), (0.0, false), (10.0, true)]
    );
    assert_eq!(
        inferred.to_reference_text().unwrap_err().to_string(),
        "the machine cannot be written in the reference's text format: label \"object_held\" is not a single \
         letter (the reference's propositions are single letters)"
    );
}

#[test]
fn without_labels_the_machine_counts_steps() {
    // Every third step pays 1; the third episode ends on its sixth step.
    let step = |i: usize| Step::new(&[], if i % 3 == 2 { 1.0 } else { 0.0 });
    let mut ended: Vec<Step> = (0..6).map(step).collect();
    ended[5].terminated = true;
    let episodes = vec![
        Episode::new((0..4).map(step).collect()),
        Episode::new((0..2).map(step).collect()),
        Episode::new(ended),
    ];
    let none: [&str; 0] = [];
    let inferred = infer(&episodes, &none, &InferenceOptions::default()).unwrap();
    // Six states: the ending on step 6 (and not on step 3) tells the two rounds apart.
    assert_eq!(inferred.states(), 6);
    let text = inferred.to_reference_text().unwrap();
    assert!(
        text.starts_with(
            "0 # initial state\n[6] # terminal state\n(0,1,'True',ConstantRewardFunction(0.0))\n"
        )
    );
    assert!(text.contains("(5,6,'True',ConstantRewardFunction(1.0))\n"));
    let from_text = Machine::from_reference_str(&text, "count.txt", &ImportOptions::default()).unwrap();
    for episode in &episodes {
        assert_eq!(
            trace(&from_text, &[], episode),
            trace(inferred.machine(), &[], episode)
        );
    }
}

#[test]
fn the_attempts_record_every_size_tried_from_the_lower_bound() {
    // Every third a pays 1: the start and the states after one and two a are told apart (by the
    // reward two, one and zero steps later), so the sizes start at 3.
    let rewards = [0.0, 0.0, 1.0, 0.0, 0.0, 1.0];
    let episodes = vec![Episode::new(
        rewards.iter().map(|&r| Step::new(&["a"], r)).collect(),
    )];
    let inferred = infer(&episodes, &["a"], &InferenceOptions::default()).unwrap();
    let tried: Vec<(usize, Option<bool>)> = inferred
        .attempts()
        .iter()
        .map(|a| (a.states, a.satisfiable))
        .collect();
    assert_eq!(tried, [(3, Some(true))]);
    // b pays 1 after nothing and 0 after a, and the start reads no b: the greedy search finds no two
    // nodes told apart together with the start, so 1 state is tried (and is unsatisfiable).
    let episodes = vec![
        Episode::new(vec![Step::new(&[], 0.0), Step::new(&["b"], 1.0)]),
        Episode::new(vec![Step::new(&["a"], 0.0), Step::new(&["b"], 0.0)]),
    ];
    let inferred = infer(&episodes, &["a", "b"], &InferenceOptions::default()).unwrap();
    let tried: Vec<(usize, Option<bool>)> = inferred
        .attempts()
        .iter()
        .map(|a| (a.states, a.satisfiable))
        .collect();
    assert_eq!(tried, [(1, Some(false)), (2, Some(true))]);
    assert!(
        inferred
            .attempts()
            .iter()
            .all(|a| a.variables > 0 && a.clauses > 0)
    );
}
