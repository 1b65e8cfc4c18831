//! How inference searches.

use std::time::Duration;

/// How [`crate::infer`] searches, with documented defaults; use as
/// `InferenceOptions { max_states: 4, ..Default::default() }`.
#[derive(Debug, Clone, PartialEq)]
pub struct InferenceOptions {
    /// The largest number of states tried (at least 1). Sizes are tried in increasing order; when even
    /// this size is impossible the result is [`crate::Error::StateBound`]. Default 10.
    pub max_states: usize,
    /// Two rewards are the same output symbol when `|a - b| <= reward_tolerance * max(1, |a|, |b|)`
    /// (absolute below 1 in magnitude, relative above). Rewards are grouped in increasing order: a group
    /// starts at its smallest reward, takes every larger reward within the tolerance of it, and the
    /// machine pays that smallest reward for the whole group. Finite and non-negative; 0 asks for
    /// exact equality. Default 1e-9.
    pub reward_tolerance: f64,
    /// Wall-clock time for the whole search (building the encodings and solving), or `None` for no
    /// limit. When it runs out the result is [`crate::Error::TimeLimit`]. Default `None`.
    pub time_limit: Option<Duration>,
    /// Solver conflicts over all the sizes tried, or `None` for no limit: a budget that, unlike time,
    /// does not depend on the machine's speed. When it runs out the result is
    /// [`crate::Error::ConflictLimit`]. Default `None`.
    pub conflict_limit: Option<u64>,
    /// Breaks the symmetry between state numberings: states are numbered in the order in which the
    /// episodes' prefix tree, read breadth first, first visits them, so each machine has one encoding.
    /// It never changes the size found; on sparse-reward tasks it makes the search several times
    /// faster. Default true.
    pub symmetry_breaking: bool,
    /// Restricts the search to machines that stay in their state on the empty label set (no label
    /// holds): "nothing happened" changes nothing, though its reward and whether it ends the episode
    /// may still depend on the state. The JIRP literature assumes it for tasks such as the office
    /// world, where most steps carry no label and a minimal machine otherwise may count them (a
    /// parity of empty steps explains sparse rewards as well as the task does). The size found is
    /// then the fewest states of such a machine. Default false.
    pub stay_on_empty: bool,
}

impl Default for InferenceOptions {
    fn default() -> Self {
        InferenceOptions {
            max_states: 10,
            reward_tolerance: 1e-9,
            time_limit: None,
            conflict_limit: None,
            symmetry_breaking: true,
            stay_on_empty: false,
        }
    }
}
