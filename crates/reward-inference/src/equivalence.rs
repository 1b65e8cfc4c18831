//! Whether two machines are the same reward function: their product searched from the initial pair of
//! phases over a set of label sets.

use std::collections::{HashMap, VecDeque};

use reward_fsm::Machine;

use crate::error::Error;

/// What one machine does on a step: the reward it pays and whether it ends the episode.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Output {
    /// The reward paid (shaping included, for a machine with shaping).
    pub reward: f64,
    /// Whether the step ends the episode (a `Terminated` or `Truncated` terminal).
    pub terminated: bool,
}

/// A shortest sequence of label sets on which two machines differ: on its last label set they pay
/// different rewards or one ends the episode and the other does not; on every earlier one they agree.
#[derive(Debug, Clone, PartialEq)]
pub struct Difference {
    /// The label sets read from the start, each the names of the labels that hold.
    pub label_sets: Vec<Vec<String>>,
    /// What the first machine does on the last label set.
    pub first: Output,
    /// What the second machine does on it.
    pub second: Output,
}

/// Every label set over `labels`: all `2^n` subsets, in the order of their bit masks (label i is bit
/// i), each listing its labels in the given order. At most 20 labels (a million sets).
pub fn every_label_set<S: AsRef<str>>(labels: &[S]) -> Result<Vec<Vec<String>>, Error> {
    const MAX: usize = 20;
    if labels.len() > MAX {
        return Err(Error::InvalidOption {
            message: format!(
                "{} labels give 2^{} label sets; at most {MAX} labels can be enumerated",
                labels.len(),
                labels.len()
            ),
        });
    }
    Ok((0..1usize << labels.len())
        .map(|mask| {
            labels
                .iter()
                .enumerate()
                .filter(|(i, _)| mask & (1 << i) != 0)
                .map(|(_, l)| l.as_ref().to_string())
                .collect()
        })
        .collect())
}

/// Searches the product of `first` and `second` breadth first from their initial phases, reading each
/// of `label_sets` in every reachable pair of phases, and returns a shortest sequence on which they
/// differ, or `None` when they agree everywhere the search reaches: the two machines then pay the same
/// rewards and end the same episodes on every sequence of those label sets. Rewards agree within
/// `tolerance` (as [`crate::InferenceOptions::reward_tolerance`]: absolute below 1 in magnitude,
/// relative above).
///
/// Both machines are bound to `labels` (a label's signal is 1.0 when it holds, 0.0 otherwise) and
/// stepped from each phase with [`reward_fsm::BoundMachine::set_phase`], so the comparison is exact
/// for machines whose step depends only on the phase and the labels (those [`crate::infer`] writes,
/// the reference's text format); a machine with `prev`, `ema` or a dwell longer than one step carries
/// state the phase does not show.
///
/// # Errors
/// [`Error::Machine`] when a machine does not bind to `labels` (a signal it declares is not a label)
/// and [`Error::MachineStep`] when it refuses a step; [`Error::InvalidOption`] for a negative or
/// non-finite tolerance or a label set naming a label not in `labels`.
pub fn first_difference<S: AsRef<str>>(
    first: &Machine,
    second: &Machine,
    labels: &[S],
    label_sets: &[Vec<String>],
    tolerance: f64,
) -> Result<Option<Difference>, Error> {
    let starts = [first.initial_phase(), second.initial_phase()];
    first_difference_from(first, second, starts, labels, label_sets, tolerance)
}

/// As [`first_difference`], with the first machine started in phase `starts[0]` and the second in
/// `starts[1]` (indices as [`Machine::phase_names`] lists them): whether those two phases are the same
/// reward function, e.g. to carry what was learned in a phase of one machine over to a phase of
/// another. [`Error::MachineStep`] for a phase that does not exist.
pub fn first_difference_from<S: AsRef<str>>(
    first: &Machine,
    second: &Machine,
    starts: [usize; 2],
    labels: &[S],
    label_sets: &[Vec<String>],
    tolerance: f64,
) -> Result<Option<Difference>, Error> {
    if !(tolerance.is_finite() && tolerance >= 0.0) {
        return Err(Error::InvalidOption {
            message: format!("the reward tolerance must be finite and non-negative, not {tolerance}"),
        });
    }
    let names: Vec<&str> = labels.iter().map(AsRef::as_ref).collect();
    let signals = label_sets
        .iter()
        .map(|set| {
            let mut values = vec![0.0; names.len()];
            for label in set {
                let i = names
                    .iter()
                    .position(|n| n == label)
                    .ok_or_else(|| Error::InvalidOption {
                        message: format!("label set names \"{label}\", which is not among the labels"),
                    })?;
                values[i] = 1.0;
            }
            Ok(values)
        })
        .collect::<Result<Vec<_>, Error>>()?;
    let mut machines = [first.bind(&names, 0.99)?, second.bind(&names, 0.99)?];
    for (machine, &start) in machines.iter_mut().zip(&starts) {
        machine.set_phase(start)?;
    }
    let initial = starts;
    // For each pair reached, the pair and label set it was reached from (None for the start).
    let mut parent: HashMap<[usize; 2], Option<([usize; 2], usize)>> = HashMap::from([(initial, None)]);
    let mut queue = VecDeque::from([initial]);
    let same = |a: f64, b: f64| (a - b).abs() <= tolerance * 1f64.max(a.abs()).max(b.abs());
    while let Some(pair) = queue.pop_front() {
        for (set, values) in signals.iter().enumerate() {
            let mut outputs = [Output {
                reward: 0.0,
                terminated: false,
            }; 2];
            let mut next = [0usize; 2];
            for (m, machine) in machines.iter_mut().enumerate() {
                machine.reset();
                machine.set_phase(pair[m])?;
                let outcome = machine.step(values)?;
                outputs[m] = Output {
                    reward: outcome.reward,
                    terminated: outcome.termination.is_some(),
                };
                next[m] = outcome.next_phase;
            }
            if !same(outputs[0].reward, outputs[1].reward) || outputs[0].terminated != outputs[1].terminated {
                let mut sets = vec![set];
                let mut at = pair;
                while let Some(Some((from, s))) = parent.get(&at) {
                    sets.push(*s);
                    at = *from;
                }
                sets.reverse();
                return Ok(Some(Difference {
                    label_sets: sets.into_iter().map(|s| label_sets[s].clone()).collect(),
                    first: outputs[0],
                    second: outputs[1],
                }));
            }
            if !outputs[0].terminated && !parent.contains_key(&next) {
                parent.insert(next, Some((pair, set)));
                queue.push_back(next);
            }
        }
    }
    Ok(None)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn machine(text: &str) -> Machine {
        Machine::from_reference_str(text, "test.txt", &Default::default()).unwrap()
    }

    #[test]
    fn a_machine_equals_itself_and_differs_from_another_by_a_shortest_sequence() {
        // "a then b pays 1", and "a then b then b pays 1", with self-loops (in the reference's
        // semantics a label set without a rule ends the episode).
        let one = machine(
            "0\n[2]\n(0,1,'a',ConstantRewardFunction(0))\n(0,0,'!a',ConstantRewardFunction(0))\n\
             (1,2,'b',ConstantRewardFunction(1))\n(1,1,'!b',ConstantRewardFunction(0))\n",
        );
        let two = machine(
            "0\n[3]\n(0,1,'a',ConstantRewardFunction(0))\n(0,0,'!a',ConstantRewardFunction(0))\n\
             (1,2,'b',ConstantRewardFunction(0))\n(1,1,'!b',ConstantRewardFunction(0))\n\
             (2,3,'b',ConstantRewardFunction(1))\n(2,2,'!b',ConstantRewardFunction(0))\n",
        );
        let sets = every_label_set(&["a", "b"]).unwrap();
        assert_eq!(
            sets,
            [
                vec![],
                vec!["a".to_string()],
                vec!["b".to_string()],
                vec!["a".to_string(), "b".to_string()]
            ]
        );
        assert_eq!(
            first_difference(&one, &one, &["a", "b"], &sets, 1e-9).unwrap(),
            None
        );
        let difference = first_difference(&one, &two, &["a", "b"], &sets, 1e-9)
            .unwrap()
            .unwrap();
        assert_eq!(
            difference.label_sets,
            [vec!["a".to_string()], vec!["b".to_string()]]
        );
        assert_eq!(
            difference.first,
            Output {
                reward: 1.0,
                terminated: true
            }
        );
        assert_eq!(
            difference.second,
            Output {
                reward: 0.0,
                terminated: false
            }
        );
        // Over label sets without b, the two cannot be told apart.
        let without_b = vec![vec![], vec!["a".to_string()]];
        assert_eq!(
            first_difference(&one, &two, &["a", "b"], &without_b, 1e-9).unwrap(),
            None
        );
        // The state after a of the first machine is the state after a, b of the second.
        assert_eq!(
            first_difference_from(&one, &two, [1, 2], &["a", "b"], &sets, 1e-9).unwrap(),
            None
        );
        assert!(
            first_difference_from(&one, &two, [1, 1], &["a", "b"], &sets, 1e-9)
                .unwrap()
                .is_some()
        );
        assert!(matches!(
            first_difference_from(&one, &two, [0, 9], &["a", "b"], &sets, 1e-9),
            Err(Error::MachineStep(_))
        ));
    }

    #[test]
    fn bad_inputs_are_errors() {
        let one =
            machine("0\n[1]\n(0,1,'a',ConstantRewardFunction(1))\n(0,0,'!a',ConstantRewardFunction(0))\n");
        let sets = vec![vec!["z".to_string()]];
        let e = first_difference(&one, &one, &["a"], &sets, 1e-9).unwrap_err();
        assert!(e.to_string().contains("\"z\""), "{e}");
        assert!(first_difference(&one, &one, &["a"], &[], f64::NAN).is_err());
        // The machine reads a; bound to b only, it does not bind.
        assert!(matches!(
            first_difference(&one, &one, &["b"], &[], 0.0),
            Err(Error::Machine(_))
        ));
        assert!(every_label_set(&["x"; 21]).is_err());
    }
}
