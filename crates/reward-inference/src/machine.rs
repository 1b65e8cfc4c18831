//! The solved machine as a table, written as RON and as the reference's text format.

use std::fmt::Write as _;

use crate::error::Error;

/// What reading a label set in a state does.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Action {
    /// The next state (the state itself when `terminated`: the episode is over).
    pub target: usize,
    pub reward: f64,
    pub terminated: bool,
}

/// The machine: for every state, the action of each label set the episodes read there. Every other
/// label set stays in the state and pays [`Table::default_reward`].
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Table {
    pub labels: Vec<String>,
    /// `actions[p]`: (label set mask, action), sorted by mask.
    pub actions: Vec<Vec<(u64, Action)>>,
}

/// A formula in disjunctive normal form: conjunctions of (label index, holds) literals.
type Dnf = Vec<Vec<(usize, bool)>>;

/// The halves of a set of label sets on label i (without it, with it), label i's bit cleared, sorted.
fn halves(set: &[u64], i: usize) -> (Vec<u64>, Vec<u64>) {
    let half = |holds: bool| {
        let mut part: Vec<u64> = set
            .iter()
            .filter(|&&m| (m & (1 << i) != 0) == holds)
            .map(|&m| m & !(1 << i))
            .collect();
        part.sort_unstable();
        part
    };
    (half(false), half(true))
}

/// A formula true exactly on the label sets in `masks` (distinct), by splitting on one label at a
/// time: a branch that holds every completion of its literals is one conjunction, and a label on
/// which the branch does not depend is not split on.
fn minterms(masks: &[u64], labels: usize) -> Dnf {
    cover(masks, labels, false)
}

/// A formula true exactly on the label sets not in `excluded`, by splitting on one label at a time
/// (a branch with no excluded set left is one conjunction; a label on which the excluded sets left do
/// not depend is not split on).
fn complement(excluded: &[u64], labels: usize) -> Dnf {
    cover(excluded, labels, true)
}

/// The one splitting of [`minterms`] and [`complement`]: the label sets in `set` (distinct), or with
/// `negated` those not in it. Below a prefix of literals, the sets it covers are all of that branch's
/// completions when the branch holds all of them (`negated`: none of them), none when it holds none
/// (`negated`: all); otherwise the branch is split on the next label it depends on.
fn cover(set: &[u64], labels: usize, negated: bool) -> Dnf {
    fn split(
        set: &[u64],
        i: usize,
        labels: usize,
        negated: bool,
        prefix: &mut Vec<(usize, bool)>,
        out: &mut Dnf,
    ) {
        let full = set.len() as u128 == 1u128 << (labels - i);
        let (all, none) = if negated {
            (set.is_empty(), full)
        } else {
            (full, set.is_empty())
        };
        if none {
            return;
        }
        if all {
            out.push(prefix.clone());
            return;
        }
        let (without, with) = halves(set, i);
        if without == with {
            split(&without, i + 1, labels, negated, prefix, out);
            return;
        }
        for (holds, part) in [(false, without), (true, with)] {
            prefix.push((i, holds));
            split(&part, i + 1, labels, negated, prefix, out);
            prefix.pop();
        }
    }
    let mut out = Vec::new();
    split(set, 0, labels, negated, &mut Vec::new(), &mut out);
    out
}

/// How a formula is written: the words for an empty conjunction and an empty disjunction, the two
/// connectives, and whether a conjunction among several is parenthesised.
struct Syntax {
    truth: &'static str,
    falsity: &'static str,
    and: &'static str,
    or: &'static str,
    parenthesise: bool,
}

/// reward-fsm's expression language (`(a && !b) || c`).
const EXPRESSION: Syntax = Syntax {
    truth: "true",
    falsity: "false",
    and: " && ",
    or: " || ",
    parenthesise: true,
};

/// The reference's text format (`a&!b|c`).
const REFERENCE: Syntax = Syntax {
    truth: "True",
    falsity: "False",
    and: "&",
    or: "|",
    parenthesise: false,
};

/// `dnf` over `labels`, written in `syntax`.
fn formula(dnf: &Dnf, labels: &[String], syntax: &Syntax) -> String {
    let conjunctions: Vec<String> = dnf
        .iter()
        .map(|c| {
            if c.is_empty() {
                return syntax.truth.to_string();
            }
            let literals: Vec<String> = c
                .iter()
                .map(|&(i, holds)| {
                    if holds {
                        labels[i].clone()
                    } else {
                        format!("!{}", labels[i])
                    }
                })
                .collect();
            literals.join(syntax.and)
        })
        .collect();
    match conjunctions.len() {
        0 => syntax.falsity.to_string(),
        1 => conjunctions.join(""),
        _ => {
            let wrapped: Vec<String> = conjunctions
                .into_iter()
                .map(|c| {
                    if syntax.parenthesise && c.contains(syntax.and) {
                        format!("({c})")
                    } else {
                        c
                    }
                })
                .collect();
            wrapped.join(syntax.or)
        }
    }
}

/// The formula in reward-fsm's expression language.
fn expr(dnf: &Dnf, labels: &[String]) -> String {
    formula(dnf, labels, &EXPRESSION)
}

/// The formula in the reference's syntax (`a&!b|c`).
fn reference_formula(dnf: &Dnf, labels: &[String]) -> String {
    formula(dnf, labels, &REFERENCE)
}

/// A reward as RON and the reference read it back exactly (Rust's shortest round-trip form).
fn number(r: f64) -> String {
    format!("{r:?}")
}

/// One state's label sets grouped by what they do.
struct Groups {
    /// (reward, masks) of the label sets that stay.
    stay: Vec<(f64, Vec<u64>)>,
    /// (target, reward, masks) of those that move.
    moves: Vec<(usize, f64, Vec<u64>)>,
    /// (reward, masks) of those that end the episode.
    ends: Vec<(f64, Vec<u64>)>,
}

impl Groups {
    fn masks_leaving(&self) -> Vec<u64> {
        let mut masks: Vec<u64> = self
            .moves
            .iter()
            .flat_map(|(_, _, m)| m.iter().copied())
            .collect();
        masks.extend(self.ends.iter().flat_map(|(_, m)| m.iter().copied()));
        masks.sort_unstable();
        masks
    }
}

/// How [`Table::to_ron_with`] writes the machine.
pub(crate) struct RonSpec<'a> {
    /// The machine's `name`.
    pub name: &'a str,
    /// Comment lines (each ending in a newline) written before `Machine(`.
    pub header: &'a str,
    /// What each label is written as in the expressions, in the order of [`Table::labels`].
    pub literals: &'a [String],
    /// The text between the braces of `signals: { ... }`.
    pub signals: &'a str,
}

impl Table {
    pub fn states(&self) -> usize {
        self.actions.len()
    }

    /// What a label set not read in state `p` pays there (it stays): the reward of the label sets that
    /// stay in `p`, when they all pay the same, else 0.
    pub fn default_reward(&self, p: usize) -> f64 {
        let groups = self.groups(p);
        match groups.stay.as_slice() {
            [(r, _)] => *r,
            _ => 0.0,
        }
    }

    fn groups(&self, p: usize) -> Groups {
        let mut groups = Groups {
            stay: Vec::new(),
            moves: Vec::new(),
            ends: Vec::new(),
        };
        for &(mask, a) in &self.actions[p] {
            let same = |r: f64| r.to_bits() == a.reward.to_bits();
            if a.terminated {
                match groups.ends.iter_mut().find(|(r, _)| same(*r)) {
                    Some((_, masks)) => masks.push(mask),
                    None => groups.ends.push((a.reward, vec![mask])),
                }
            } else if a.target == p {
                match groups.stay.iter_mut().find(|(r, _)| same(*r)) {
                    Some((_, masks)) => masks.push(mask),
                    None => groups.stay.push((a.reward, vec![mask])),
                }
            } else {
                match groups
                    .moves
                    .iter_mut()
                    .find(|(q, r, _)| *q == a.target && same(*r))
                {
                    Some((_, _, masks)) => masks.push(mask),
                    None => groups.moves.push((a.target, a.reward, vec![mask])),
                }
            }
        }
        groups.moves.sort_by_key(|(q, _, _)| *q);
        groups
    }

    /// The machine in reward-fsm's RON format: phase `u<p>` per state, a `self_loop` term per reward
    /// of the label sets that stay, a transition `u<p>_to_u<q>` per move (a second one with another
    /// reward gets `_2`), and a `Terminated` terminal `u<p>_to_u<n>` per ending (n the number of states,
    /// as in the reference text).
    pub fn to_ron(&self) -> String {
        let signals: Vec<String> = self.labels.iter().map(|l| format!("\"{l}\": Bool")).collect();
        self.to_ron_with(&RonSpec {
            name: "inferred",
            header: "",
            literals: &self.labels,
            signals: &signals.join(", "),
        })
    }

    /// [`Table::to_ron`] with each label written as `spec.literals[i]` in the expressions, the signals
    /// declared as `spec.signals`, the machine named `spec.name` and `spec.header`'s comment lines
    /// after the usual ones.
    pub fn to_ron_with(&self, spec: &RonSpec<'_>) -> String {
        let n = self.states();
        let labels = spec.literals;
        let width = labels.len();
        let mut out = String::new();
        out.push_str("// A minimal reward machine inferred from labelled episodes (reward-inference).\n");
        out.push_str(
            "// A label set the episodes never read in a phase stays there and pays the reward of the\n",
        );
        out.push_str("// phase's other self-loops when they all pay the same, else 0.\n");
        out.push_str(spec.header);
        let _ = write!(out, "Machine(\n    name: \"{}\",\n    signals: {{", spec.name);
        out.push_str(spec.signals);
        out.push_str("},\n    initial: \"u0\",\n    phases: [\n");
        let mut terminals = Vec::new();
        for p in 0..n {
            let groups = self.groups(p);
            let mut terms = Vec::new();
            match groups.stay.as_slice() {
                // One reward for staying: it also covers the label sets never read here.
                [(r, _)] => {
                    if *r != 0.0 {
                        let when = expr(&complement(&groups.masks_leaving(), width), labels);
                        terms.push(format!(
                            "Term(name: \"self_loop\", weight: {}, expr: \"{when}\")",
                            number(*r)
                        ));
                    }
                }
                stay => {
                    for (r, masks) in stay.iter().filter(|(r, _)| *r != 0.0) {
                        let name = match terms.len() {
                            0 => "self_loop".to_string(),
                            k => format!("self_loop_{}", k + 1),
                        };
                        let when = expr(&minterms(masks, width), labels);
                        terms.push(format!(
                            "Term(name: \"{name}\", weight: {}, expr: \"{when}\")",
                            number(*r)
                        ));
                    }
                }
            }
            let mut transitions = Vec::new();
            let mut names: Vec<String> = Vec::new();
            let mut unique = |base: String| {
                let mut name = base.clone();
                let mut k = 2;
                while names.contains(&name) {
                    name = format!("{base}_{k}");
                    k += 1;
                }
                names.push(name.clone());
                name
            };
            for (q, r, masks) in &groups.moves {
                transitions.push(format!(
                    "Transition(name: \"{}\", to: \"u{q}\", when: \"{}\", bonus: {})",
                    unique(format!("u{p}_to_u{q}")),
                    expr(&minterms(masks, width), labels),
                    number(*r)
                ));
            }
            for (r, masks) in &groups.ends {
                terminals.push(format!(
                    "Terminal(name: \"{}\", kind: Terminated, when: \"{}\", reward: {}, phases: [\"u{p}\"])",
                    unique(format!("u{p}_to_u{n}")),
                    expr(&minterms(masks, width), labels),
                    number(*r)
                ));
            }
            let _ = write!(out, "        Phase(\n            name: \"u{p}\",\n");
            if !terms.is_empty() {
                out.push_str("            terms: [\n");
                for t in &terms {
                    let _ = writeln!(out, "                {t},");
                }
                out.push_str("            ],\n");
            }
            if !transitions.is_empty() {
                out.push_str("            transitions: [\n");
                for t in &transitions {
                    let _ = writeln!(out, "                {t},");
                }
                out.push_str("            ],\n");
            }
            out.push_str("        ),\n");
        }
        out.push_str("    ],\n");
        if !terminals.is_empty() {
            out.push_str("    terminals: [\n");
            for t in &terminals {
                let _ = writeln!(out, "        {t},");
            }
            out.push_str("    ],\n");
        }
        out.push_str(")\n");
        out
    }

    /// The machine in the reference's text format: states 0 to n - 1 (0 initial), terminal state n, one
    /// line per pair of states. Fails where the format cannot say it: a label that is not a single
    /// letter, or two rewards on one pair of states (the reference keeps one per pair, and every ending
    /// of a state is the same pair, since all terminal states share one id).
    pub fn to_reference_text(&self) -> Result<String, Error> {
        let n = self.states();
        let labels = &self.labels;
        let width = labels.len();
        if let Some(label) = labels
            .iter()
            .find(|l| l.len() != 1 || !l.chars().all(|c| c.is_ascii_alphabetic()))
        {
            return Err(Error::NotReferenceFormat {
                reason: format!(
                    "label \"{label}\" is not a single letter (the reference's propositions are single letters)"
                ),
            });
        }
        let mut lines = Vec::new();
        let mut any_end = false;
        for p in 0..n {
            let groups = self.groups(p);
            let two = |what: String, a: f64, b: f64, why: &str| Error::NotReferenceFormat {
                reason: format!(
                    "{what} with two rewards, {} and {} (the reference keeps one reward per pair of states{why})",
                    number(a),
                    number(b)
                ),
            };
            if let [(a, _), (b, _), ..] = groups.stay.as_slice() {
                return Err(two(format!("state {p} stays in itself"), *a, *b, ""));
            }
            for (i, (q, a, _)) in groups.moves.iter().enumerate() {
                if let Some((_, b, _)) = groups.moves[i + 1..].iter().find(|(q2, _, _)| q2 == q) {
                    return Err(two(format!("state {p} moves to state {q}"), *a, *b, ""));
                }
            }
            if let [(a, _), (b, _), ..] = groups.ends.as_slice() {
                let why = ", and a state's transitions into terminal states are one pair";
                return Err(two(format!("state {p} ends the episode"), *a, *b, why));
            }
            for (q, r, masks) in &groups.moves {
                lines.push(format!(
                    "({p},{q},'{}',ConstantRewardFunction({}))",
                    reference_formula(&minterms(masks, width), labels),
                    number(*r)
                ));
            }
            if let Some((r, masks)) = groups.ends.first() {
                any_end = true;
                lines.push(format!(
                    "({p},{n},'{}',ConstantRewardFunction({}))",
                    reference_formula(&minterms(masks, width), labels),
                    number(*r)
                ));
            }
            // Staying covers every other label set, so no step falls off the machine.
            let stay = complement(&groups.masks_leaving(), width);
            if !stay.is_empty() {
                lines.push(format!(
                    "({p},{p},'{}',ConstantRewardFunction({}))",
                    reference_formula(&stay, labels),
                    number(self.default_reward(p))
                ));
            }
        }
        let terminal = if any_end {
            format!("[{n}]")
        } else {
            "[]".to_string()
        };
        let mut out = format!("0 # initial state\n{terminal} # terminal state\n");
        for line in lines {
            out.push_str(&line);
            out.push('\n');
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_complement_holds_exactly_off_the_excluded_sets() {
        for labels in 0..5usize {
            let all = 1u64 << labels;
            // Every subset of label sets of up to 4 labels (and a sample for 4).
            let step = if labels == 4 { 97 } else { 1 };
            let mut family = 0u64;
            while family < (1u64 << all) {
                let excluded: Vec<u64> = (0..all).filter(|m| family & (1 << m) != 0).collect();
                let dnf = complement(&excluded, labels);
                for mask in 0..all {
                    let holds = dnf
                        .iter()
                        .any(|c| c.iter().all(|&(i, v)| (mask & (1 << i) != 0) == v));
                    assert_eq!(
                        holds,
                        !excluded.contains(&mask),
                        "{labels} labels, {excluded:?}, {mask}"
                    );
                }
                family += step;
            }
        }
    }

    #[test]
    fn the_cover_holds_exactly_on_its_sets() {
        for labels in 0..5usize {
            let all = 1u64 << labels;
            let step = if labels == 4 { 97 } else { 1 };
            let mut family = 0u64;
            while family < (1u64 << all) {
                let sets: Vec<u64> = (0..all).filter(|m| family & (1 << m) != 0).collect();
                let dnf = minterms(&sets, labels);
                for mask in 0..all {
                    let holds = dnf
                        .iter()
                        .any(|c| c.iter().all(|&(i, v)| (mask & (1 << i) != 0) == v));
                    assert_eq!(holds, sets.contains(&mask), "{labels} labels, {sets:?}, {mask}");
                }
                family += step;
            }
        }
    }

    #[test]
    fn formulas_are_written_in_both_syntaxes() {
        let labels = vec!["a".to_string(), "b".to_string()];
        let dnf = minterms(&[0b01, 0b10], 2);
        assert_eq!(expr(&dnf, &labels), "(!a && b) || (a && !b)");
        assert_eq!(reference_formula(&dnf, &labels), "!a&b|a&!b");
        assert_eq!(expr(&complement(&[], 2), &labels), "true");
        assert_eq!(reference_formula(&complement(&[], 2), &labels), "True");
        assert_eq!(expr(&complement(&[0, 1, 2, 3], 2), &labels), "false");
        assert_eq!(expr(&complement(&[0b00, 0b01], 2), &labels), "b");
        assert_eq!(expr(&minterms(&[0b00, 0b01], 2), &labels), "!b");
        assert_eq!(expr(&minterms(&[0b00, 0b01, 0b10, 0b11], 2), &labels), "true");
        assert_eq!(
            reference_formula(&minterms(&[0b01, 0b11, 0b10], 2), &labels),
            "!a&b|a"
        );
        assert_eq!(number(1.0), "1.0");
        assert_eq!(number(-0.1), "-0.1");
    }
}
