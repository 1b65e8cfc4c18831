//! A machine inferred from labels, written over an environment's signals: it loads in reward-fsm and
//! steps over the signal rows exactly as the label machine steps over their labels.

use reward_fsm::SignalType;
use reward_inference::{Episode, Grounding, InferenceOptions, Step, infer};

use crate::common::Rng;

/// The environment: a number `x` in 0..1 and a flag, recorded per step.
const SIGNALS: [&str; 3] = ["x", "noise", "flag"];

/// The labels, defined once over the signals (the sequence task: `a`, then `b`, pays 1 and ends).
const LABELS: [(&str, &str); 2] = [("a", "x > 0.5 && !flag"), ("b", "flag && x < 0.3")];

fn grounding() -> Grounding {
    Grounding::new(&LABELS, &[("x", SignalType::Number), ("flag", SignalType::Bool)]).unwrap()
}

/// Random rows of (x, noise, flag), with the teacher's rewards from the labels: b after a pays 1 and
/// ends the episode; nothing else pays.
fn episodes(rng: &mut Rng, count: usize) -> (Vec<Vec<[f64; 3]>>, Vec<Episode>) {
    let grounding = grounding();
    let mut labeller = grounding.labeller(&SIGNALS).unwrap();
    let (mut rows, mut episodes) = (Vec::new(), Vec::new());
    for _ in 0..count {
        labeller.reset();
        let (mut signal_rows, mut steps) = (Vec::new(), Vec::new());
        let mut seen_a = false;
        for _ in 0..(5 + rng.below(20)) {
            let row = [
                rng.below(100) as f64 / 100.0,
                rng.below(7) as f64,
                f64::from(u8::from(rng.chance(0.4))),
            ];
            let labels: Vec<&str> = labeller.labels(&row).unwrap();
            let done = seen_a && labels.contains(&"b");
            seen_a |= labels.contains(&"a");
            signal_rows.push(row);
            steps.push(if done {
                Step::terminating(&labels, 1.0)
            } else {
                Step::new(&labels, 0.0)
            });
            if done {
                break;
            }
        }
        rows.push(signal_rows);
        episodes.push(Episode::new(steps));
    }
    (rows, episodes)
}

#[test]
fn the_labeller_computes_the_definitions() {
    let mut labeller = grounding().labeller(&SIGNALS).unwrap();
    assert_eq!(labeller.labels(&[0.7, 3.0, 0.0]).unwrap(), ["a"]);
    assert_eq!(labeller.labels(&[0.7, 3.0, 1.0]).unwrap(), Vec::<&str>::new());
    assert_eq!(labeller.labels(&[0.1, 3.0, 1.0]).unwrap(), ["b"]);
    assert!(labeller.labels(&[f64::NAN, 0.0, 1.0]).is_err());
}

#[test]
fn the_grounded_machine_steps_as_the_label_machine() {
    let mut rng = Rng(29);
    let (rows, episodes) = episodes(&mut rng, 60);
    let inferred = infer(&episodes, &["a", "b"], &InferenceOptions::default()).unwrap();
    assert_eq!(inferred.states(), 2);
    let text = inferred
        .to_grounded_ron(&grounding(), "grounded", "Test machine.\nOver x and flag.")
        .unwrap();
    assert!(
        text.contains("// Test machine.\n// Over x and flag.\nMachine(\n    name: \"grounded\""),
        "{text}"
    );
    assert!(
        text.contains("signals: {\"x\": Number, \"flag\": Bool}"),
        "{text}"
    );
    assert!(text.contains("(x > 0.5 && !flag)"), "{text}");
    let grounded = reward_fsm::Machine::from_ron_str(&text, "grounded.ron").unwrap();
    assert!(grounded.warnings().is_empty(), "{:?}", grounded.warnings());
    let mut over_signals = grounded.bind(&SIGNALS, 0.99).unwrap();
    let mut over_labels = inferred.machine().bind(&["a", "b"], 0.99).unwrap();
    let mut steps = 0;
    for (signal_rows, episode) in rows.iter().zip(&episodes) {
        over_signals.reset();
        over_labels.reset();
        for (row, step) in signal_rows.iter().zip(&episode.steps) {
            let labels = ["a", "b"].map(|l| f64::from(u8::from(step.labels.iter().any(|s| s == l))));
            let g = over_signals.step(row).unwrap();
            let (g_phase, g_next, g_reward, g_end) = (g.phase, g.next_phase, g.reward, g.terminated());
            let l = over_labels.step(&labels).unwrap();
            assert_eq!(
                (g_phase, g_next, g_reward, g_end),
                (l.phase, l.next_phase, l.reward, l.terminated())
            );
            assert_eq!((g_reward, g_end), (step.reward, step.terminated));
            steps += 1;
        }
    }
    assert!(steps > 300, "{steps}");
}

#[test]
fn a_label_without_definition_is_named() {
    let mut rng = Rng(3);
    let (_, episodes) = episodes(&mut rng, 30);
    let inferred = infer(&episodes, &["a", "b"], &InferenceOptions::default()).unwrap();
    let partial = Grounding::new(
        &LABELS[..1],
        &[("x", SignalType::Number), ("flag", SignalType::Bool)],
    )
    .unwrap();
    let err = inferred.to_grounded_ron(&partial, "m", "").unwrap_err();
    assert_eq!(
        err.to_string(),
        "label \"b\" has no definition over the environment's signals (defined: \"a\")"
    );
}
