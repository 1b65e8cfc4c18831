//! The episodes checked and folded into a prefix tree: label sets as bit masks, rewards as output
//! symbols, and every disagreement between episodes found before any solving.

use std::collections::HashMap;

use crate::episode::Episode;
use crate::error::Error;
use crate::options::InferenceOptions;

/// The most labels a label set (one `u64`) holds.
pub(crate) const MAX_LABELS: usize = 64;

/// What a step outputs: a reward symbol and whether it ends the episode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub(crate) struct Output {
    /// Index into [`Sample::rewards`].
    pub reward: usize,
    pub terminated: bool,
}

/// An edge of the prefix tree: the label set read, the output, the node reached.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Edge {
    /// Index into [`Sample::label_sets`].
    pub label_set: usize,
    /// Index into [`Sample::outputs`].
    pub output: usize,
    pub child: usize,
}

/// The prefix tree of the episodes: node 0 is the empty prefix; each node's edges are sorted by label
/// set. Nodes are numbered breadth first.
#[derive(Debug, Clone)]
pub(crate) struct Tree {
    pub edges: Vec<Vec<Edge>>,
}

impl Tree {
    pub fn nodes(&self) -> usize {
        self.edges.len()
    }
}

/// The episodes, checked and folded.
#[derive(Debug, Clone)]
pub(crate) struct Sample {
    pub labels: Vec<String>,
    /// The distinct label sets that occur, as bit masks over `labels` (bit i: label i holds), sorted.
    pub label_sets: Vec<u64>,
    /// One reward per output symbol, increasing: the smallest reward of its group.
    pub rewards: Vec<f64>,
    /// The distinct outputs that occur.
    pub outputs: Vec<Output>,
    pub tree: Tree,
}

/// Whether `name` can be a signal of a reward-fsm machine.
pub(crate) fn is_signal_name(name: &str) -> bool {
    let mut chars = name.chars();
    let identifier = matches!(chars.next(), Some(c) if c.is_ascii_alphabetic() || c == '_')
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_');
    identifier && !matches!(name, "episode_step" | "steps_in_phase" | "true" | "false")
}

/// Whether `a` and `b` are the same reward under the tolerance.
pub(crate) fn same_reward(a: f64, b: f64, tolerance: f64) -> bool {
    (a - b).abs() <= tolerance * 1f64.max(a.abs()).max(b.abs())
}

pub(crate) fn check_options(options: &InferenceOptions) -> Result<(), Error> {
    if options.max_states == 0 {
        return Err(Error::InvalidOption {
            message: "max_states is 0; a machine has at least 1 state".to_string(),
        });
    }
    if !options.reward_tolerance.is_finite() || options.reward_tolerance < 0.0 {
        return Err(Error::InvalidOption {
            message: format!(
                "reward_tolerance is {}; it must be a finite number >= 0",
                options.reward_tolerance
            ),
        });
    }
    Ok(())
}

/// Checks the label names and the episodes and builds the prefix tree.
pub(crate) fn build<S: AsRef<str>>(
    episodes: &[Episode],
    labels: &[S],
    tolerance: f64,
) -> Result<Sample, Error> {
    let labels: Vec<String> = labels.iter().map(|l| l.as_ref().to_string()).collect();
    for (i, label) in labels.iter().enumerate() {
        if labels[..i].contains(label) {
            return Err(Error::DuplicateLabel {
                label: label.clone(),
                labels: labels.clone(),
            });
        }
        if !is_signal_name(label) {
            return Err(Error::InvalidLabelName { label: label.clone() });
        }
    }
    if labels.len() > MAX_LABELS {
        return Err(Error::TooManyLabels {
            count: labels.len(),
            max: MAX_LABELS,
        });
    }
    if episodes.iter().all(|e| e.steps.is_empty()) {
        return Err(Error::EmptyInput {
            episodes: episodes.len(),
        });
    }
    let index: HashMap<&str, usize> = labels.iter().enumerate().map(|(i, l)| (l.as_str(), i)).collect();

    // Every step's label set as a mask, and its reward checked.
    let mut masks: Vec<Vec<u64>> = Vec::with_capacity(episodes.len());
    let mut all_rewards = Vec::new();
    for (e, episode) in episodes.iter().enumerate() {
        let len = episode.steps.len();
        let mut episode_masks = Vec::with_capacity(len);
        for (s, step) in episode.steps.iter().enumerate() {
            let mut mask = 0u64;
            for name in &step.labels {
                match index.get(name.as_str()) {
                    Some(&i) => mask |= 1 << i,
                    None => {
                        return Err(Error::UnknownLabel {
                            episode: e,
                            step: s,
                            label: name.clone(),
                            labels: labels.clone(),
                        });
                    }
                }
            }
            if !step.reward.is_finite() {
                return Err(Error::NonFiniteReward {
                    episode: e,
                    step: s,
                    reward: step.reward,
                });
            }
            if step.terminated && s + 1 < len {
                return Err(Error::TerminatedBeforeEnd {
                    episode: e,
                    step: s,
                    len,
                });
            }
            all_rewards.push(step.reward);
            episode_masks.push(mask);
        }
        masks.push(episode_masks);
    }

    let mut label_sets: Vec<u64> = masks.iter().flatten().copied().collect();
    label_sets.sort_unstable();
    label_sets.dedup();

    // Reward groups over the sorted distinct rewards: each starts at its smallest value.
    all_rewards.sort_by(f64::total_cmp);
    all_rewards.dedup_by(|a, b| a.to_bits() == b.to_bits());
    let mut rewards: Vec<f64> = Vec::new();
    for &r in &all_rewards {
        match rewards.last() {
            Some(&start) if same_reward(start, r, tolerance) => {}
            _ => rewards.push(r),
        }
    }
    let symbol = |r: f64| rewards.partition_point(|&start| start <= r).saturating_sub(1);

    // The prefix tree, with the first episode through each edge kept for messages.
    struct Building {
        label_set: usize,
        output: usize,
        child: usize,
        episode: usize,
    }
    let mut nodes: Vec<Vec<Building>> = vec![Vec::new()];
    let mut lookup: HashMap<(usize, usize), usize> = HashMap::new();
    let mut outputs: Vec<Output> = Vec::new();
    for (e, episode) in episodes.iter().enumerate() {
        let mut node = 0;
        for (s, (step, &mask)) in episode.steps.iter().zip(&masks[e]).enumerate() {
            let label_set = label_sets.binary_search(&mask).unwrap_or(0);
            let out = Output {
                reward: symbol(step.reward),
                terminated: step.terminated,
            };
            let output = match outputs.iter().position(|o| *o == out) {
                Some(i) => i,
                None => {
                    outputs.push(out);
                    outputs.len() - 1
                }
            };
            match lookup.get(&(node, label_set)) {
                Some(&edge) => {
                    let existing = &nodes[node][edge];
                    if existing.output != output {
                        let first = existing.episode;
                        let first_step = &episodes[first].steps[s];
                        return Err(Error::Inconsistent {
                            first,
                            second: e,
                            step: s,
                            first_reward: first_step.reward,
                            second_reward: step.reward,
                            first_terminated: first_step.terminated,
                            second_terminated: step.terminated,
                        });
                    }
                    node = existing.child;
                }
                None => {
                    let child = nodes.len();
                    nodes.push(Vec::new());
                    lookup.insert((node, label_set), nodes[node].len());
                    nodes[node].push(Building {
                        label_set,
                        output,
                        child,
                        episode: e,
                    });
                    node = child;
                }
            }
        }
    }

    // Renumber breadth first, each node's edges by label set.
    for edges in &mut nodes {
        edges.sort_by_key(|b| b.label_set);
    }
    let mut order = vec![0usize];
    let mut new_id = vec![usize::MAX; nodes.len()];
    new_id[0] = 0;
    let mut head = 0;
    while head < order.len() {
        let old = order[head];
        head += 1;
        for b in &nodes[old] {
            new_id[b.child] = order.len();
            order.push(b.child);
        }
    }
    let edges = order
        .iter()
        .map(|&old| {
            nodes[old]
                .iter()
                .map(|b| Edge {
                    label_set: b.label_set,
                    output: b.output,
                    child: new_id[b.child],
                })
                .collect()
        })
        .collect();

    Ok(Sample {
        labels,
        label_sets,
        rewards,
        outputs,
        tree: Tree { edges },
    })
}
