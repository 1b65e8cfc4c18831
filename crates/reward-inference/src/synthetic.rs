//! Synthetic reward machines and their episodes, to measure and test inference with known answers:
//! plain Mealy machines over label-set masks ([`SyntheticMachine`]: random ones, and sequence tasks
//! as in the office world), the episodes they give on random label sets or on grid-world walks, and
//! the size of their minimal form. `robobo-lab bench inference` and this crate's tests draw from them.
//!
//! ```
//! use reward_inference::synthetic::{SplitMix64, SyntheticMachine};
//! use reward_inference::{InferenceOptions, infer};
//!
//! let mut rng = SplitMix64(7);
//! let task = SyntheticMachine::task(&mut rng, 3, 3); // two goals in turn; the third label ends it
//! let episodes = task.walks(&mut rng, 300, 30);
//! let inferred = infer(&episodes, &task.labels, &InferenceOptions::default())?;
//! assert!(inferred.states() <= task.minimal_states());
//! # Ok::<(), reward_inference::Error>(())
//! ```

use crate::episode::{Episode, Step};

/// splitmix64 (Steele, Lea and Flood, 2014), seeded by its state: a tiny generator so that every
/// synthetic sample is reproducible from one number. Written here because it is eight lines and keeps
/// this crate, which the Python package links, free of a random-number dependency.
#[derive(Debug, Clone)]
pub struct SplitMix64(pub u64);

impl SplitMix64 {
    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in `0..n` (`n` at least 1).
    pub fn below(&mut self, n: usize) -> usize {
        (self.next_u64() % n as u64) as usize
    }

    /// True with probability `p`.
    pub fn chance(&mut self, p: f64) -> bool {
        ((self.next_u64() >> 11) as f64 / (1u64 << 53) as f64) < p
    }
}

/// What a generator does on one label set in one state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Entry {
    /// The next state (ignored when `terminated`).
    pub target: usize,
    /// The reward paid.
    pub reward: f64,
    /// Whether the step ends the episode.
    pub terminated: bool,
}

/// A Mealy machine over label sets: `table[p][mask]`, state 0 initial; every label set has an entry
/// (bit i of `mask` is label i).
#[derive(Debug, Clone, PartialEq)]
pub struct SyntheticMachine {
    /// The label names, `a`, `b`, ... for the generated ones.
    pub labels: Vec<String>,
    /// `table[state][mask]`: what reading that label set in that state does.
    pub table: Vec<Vec<Entry>>,
}

impl SyntheticMachine {
    /// A machine of `table` over the labels `a`, `b`, ... (`labels` of them).
    fn lettered(table: Vec<Vec<Entry>>, labels: usize) -> SyntheticMachine {
        SyntheticMachine {
            labels: (0..labels)
                .map(|i| ((b'a' + i as u8) as char).to_string())
                .collect(),
            table,
        }
    }

    /// The number of states (not necessarily minimal: see [`Self::minimal_states`]).
    pub fn states(&self) -> usize {
        self.table.len()
    }

    /// The number of label sets, `2^labels`.
    pub fn label_sets(&self) -> usize {
        1 << self.labels.len()
    }

    /// A random machine: targets uniform, rewards from `rewards`, each entry terminal with
    /// probability `p_end`.
    pub fn random(
        rng: &mut SplitMix64,
        states: usize,
        labels: usize,
        rewards: &[f64],
        p_end: f64,
    ) -> SyntheticMachine {
        let table = (0..states)
            .map(|_| {
                (0..1usize << labels)
                    .map(|_| Entry {
                        target: rng.below(states),
                        reward: rewards[rng.below(rewards.len())],
                        terminated: rng.chance(p_end),
                    })
                    .collect()
            })
            .collect();
        SyntheticMachine::lettered(table, labels)
    }

    /// A sequence task as in the office world: state p advances when its own label (one of the first
    /// `labels - 1`, drawn at random) holds alone, the last state's label pays 1 and ends the episode,
    /// the last label (a hazard) ends it paying 0, and every other label set stays, paying 0.
    pub fn task(rng: &mut SplitMix64, states: usize, labels: usize) -> SyntheticMachine {
        let hazard = 1usize << (labels - 1);
        let goals: Vec<usize> = (0..states).map(|_| 1 << rng.below(labels - 1)).collect();
        let table = (0..states)
            .map(|p| {
                (0..1usize << labels)
                    .map(|mask| {
                        let (target, reward, terminated) = if mask & hazard != 0 {
                            (p, 0.0, true)
                        } else if mask == goals[p] {
                            if p + 1 == states {
                                (p, 1.0, true)
                            } else {
                                (p + 1, 0.0, false)
                            }
                        } else {
                            (p, 0.0, false)
                        };
                        Entry {
                            target,
                            reward,
                            terminated,
                        }
                    })
                    .collect()
            })
            .collect();
        SyntheticMachine::lettered(table, labels)
    }

    /// Grid-world walks: no label on half of the steps, one label on the others (the last label half
    /// as often as each other one).
    pub fn walks(&self, rng: &mut SplitMix64, count: usize, max_len: usize) -> Vec<Episode> {
        let others = self.labels.len() - 1;
        (0..count)
            .map(|_| {
                let len = 1 + rng.below(max_len);
                let masks: Vec<usize> = (0..len)
                    .map(|_| {
                        if rng.chance(0.5) {
                            return 0;
                        }
                        let r = rng.below(2 * others + 1);
                        if r == 2 * others {
                            1 << others
                        } else {
                            1 << (r % others)
                        }
                    })
                    .collect();
                self.episode(&masks)
            })
            .collect()
    }

    /// The episode the machine gives on these label sets: cut at its first terminal step.
    pub fn episode(&self, masks: &[usize]) -> Episode {
        let mut state = 0;
        let mut steps = Vec::new();
        for &mask in masks {
            let e = self.table[state][mask];
            steps.push(Step {
                labels: self.names(mask),
                reward: e.reward,
                terminated: e.terminated,
            });
            if e.terminated {
                break;
            }
            state = e.target;
        }
        Episode::new(steps)
    }

    /// `count` episodes of random label sets, each of a random length in `1..=max_len`.
    pub fn episodes(&self, rng: &mut SplitMix64, count: usize, max_len: usize) -> Vec<Episode> {
        (0..count)
            .map(|_| {
                let len = 1 + rng.below(max_len);
                let masks: Vec<usize> = (0..len).map(|_| rng.below(self.label_sets())).collect();
                self.episode(&masks)
            })
            .collect()
    }

    /// The names of the labels in `mask`.
    pub fn names(&self, mask: usize) -> Vec<String> {
        (0..self.labels.len())
            .filter(|i| mask & (1 << i) != 0)
            .map(|i| self.labels[i].clone())
            .collect()
    }

    /// The number of states of the machine's minimal form: its states reachable from 0 (through steps
    /// that do not end the episode), merged when no sequence of label sets tells them apart.
    pub fn minimal_states(&self) -> usize {
        let mut reachable = vec![false; self.states()];
        let mut stack = vec![0];
        reachable[0] = true;
        while let Some(p) = stack.pop() {
            for e in &self.table[p] {
                if !e.terminated && !reachable[e.target] {
                    reachable[e.target] = true;
                    stack.push(e.target);
                }
            }
        }
        // Partition refinement: a state's signature is its outputs and its successors' classes.
        let mut class = vec![0usize; self.states()];
        let mut count = 0;
        loop {
            let mut signatures: Vec<Vec<(u64, bool, usize)>> = Vec::new();
            let mut next = vec![usize::MAX; self.states()];
            for p in (0..self.states()).filter(|&p| reachable[p]) {
                let signature: Vec<(u64, bool, usize)> = self.table[p]
                    .iter()
                    .map(|e| {
                        let successor = if e.terminated { usize::MAX } else { class[e.target] };
                        (e.reward.to_bits(), e.terminated, successor)
                    })
                    .collect();
                next[p] = match signatures.iter().position(|s| *s == signature) {
                    Some(i) => i,
                    None => {
                        signatures.push(signature);
                        signatures.len() - 1
                    }
                };
            }
            if signatures.len() == count {
                return count;
            }
            count = signatures.len();
            class = next;
        }
    }
}
