//! The text format of the reference implementation of reward machines (Toro Icarte et al., the public
//! `reward_machines` repository, `reward_machine.py`), read without evaluating anything, and mapped onto
//! phases, rules and terminals. The format, the mapping and every place where the reference's code and
//! comments disagree are described in `FORMAT.md` ("Reward machines in the reference's text format").
//!
//! The reference reads each line with Python's `eval`; this is a hand-written recogniser of exactly the
//! line shapes its files use (a state, a list of states, `(u1, u2, 'dnf', Function(args))`), because a
//! general Python-literal parser would accept far more than the format means and locate errors worse.

use crate::error::{Error, ErrorKind};
use crate::locate::Position;
use crate::spec::{
    MachineSpec, PhaseSpec, ShapingSpec, SignalType, TermSpec, TerminalKind, TerminalSpec, Text,
    TransitionSpec,
};

/// Which behaviour an imported machine follows where the reference's code and its comments disagree.
/// `#[non_exhaustive]`: a later version may add the semantics of another implementation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[non_exhaustive]
pub enum Semantics {
    /// What the reference's code does (the behaviour its published results came from):
    /// - a step that matches no transition ends the episode and pays the reward of the state's
    ///   transition into a terminal state, if it has one (the code looks the reward up under the single
    ///   terminal id `-1`), else 0;
    /// - transitions are kept per (state, next state) pair, every terminal state being one next state:
    ///   a later line for the same pair replaces the formula and the reward of the earlier one, at the
    ///   earlier one's place in the priority order.
    #[default]
    Reference,
    /// What the reference's comments and docstrings say: a step that matches no transition "falls from
    /// the reward machine" and receives a reward of zero (it still ends the episode); every line is its
    /// own transition, checked in file order, and each terminal state keeps its own transitions.
    AsCommented,
}

/// How to import a reference-format machine.
///
/// `#[non_exhaustive]`: a later version may add options, so it is built from [`Default`] (reference
/// semantics, no shaping) with the `with_` methods, or by setting its public fields on a default value.
///
/// ```
/// use reward_fsm::{ImportOptions, Semantics};
///
/// let options = ImportOptions::default()
///     .with_semantics(Semantics::AsCommented)
///     .with_automatic_shaping(Some(0.9));
/// assert_eq!((options.semantics, options.automatic_shaping), (Semantics::AsCommented, Some(0.9)));
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[non_exhaustive]
pub struct ImportOptions {
    /// Reference (default) or commented semantics.
    pub semantics: Semantics,
    /// `Some(gamma)`: automatic shaping, potentials by value iteration with this discount (the
    /// reference's `add_reward_shaping(gamma, rs_gamma)` takes its `rs_gamma` here).
    pub automatic_shaping: Option<f64>,
}

impl ImportOptions {
    /// These options with `semantics`.
    #[must_use]
    pub fn with_semantics(mut self, semantics: Semantics) -> Self {
        self.semantics = semantics;
        self
    }

    /// These options with automatic shaping at discount `gamma` (`Some`), or without it (`None`).
    #[must_use]
    pub fn with_automatic_shaping(mut self, gamma: Option<f64>) -> Self {
        self.automatic_shaping = gamma;
        self
    }
}

/// A formula literal: a proposition, `True` or `False`, negated an odd number of times or not.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Atom {
    Prop(char),
    Const(bool),
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Literal {
    negated: bool,
    atom: Atom,
}

/// A formula in disjunctive normal form, as `evaluate_dnf` reads it: `|` splits first, then `&`, then
/// leading `!`s.
#[derive(Debug, Clone, PartialEq)]
struct Dnf(Vec<Vec<Literal>>);

impl Dnf {
    fn eval(&self, props: &[char], valuation: u32) -> bool {
        let holds = |prop: char| {
            props
                .iter()
                .position(|&p| p == prop)
                .is_some_and(|i| valuation & (1 << i) != 0)
        };
        self.0.iter().any(|conjunct| {
            conjunct.iter().all(|literal| {
                let value = match literal.atom {
                    Atom::Prop(p) => holds(p),
                    Atom::Const(c) => c,
                };
                value != literal.negated
            })
        })
    }

    /// The formula in the expression language.
    fn to_expr(&self) -> String {
        let conjuncts: Vec<String> = self
            .0
            .iter()
            .map(|conjunct| {
                let literals: Vec<String> = conjunct
                    .iter()
                    .map(|l| {
                        let atom = match l.atom {
                            Atom::Prop(p) => p.to_string(),
                            Atom::Const(c) => c.to_string(),
                        };
                        if l.negated { format!("!{atom}") } else { atom }
                    })
                    .collect();
                literals.join(" && ")
            })
            .collect();
        if conjuncts.len() > 1 && conjuncts.iter().any(|c| c.contains("&&")) {
            let wrapped: Vec<String> = conjuncts
                .iter()
                .map(|c| {
                    if c.contains("&&") {
                        format!("({c})")
                    } else {
                        c.clone()
                    }
                })
                .collect();
            wrapped.join(" || ")
        } else {
            conjuncts.join(" || ")
        }
    }
}

/// One transition line.
#[derive(Debug, Clone)]
struct Line {
    from: u64,
    to: u64,
    formula: Dnf,
    reward: f64,
}

/// A parsed file.
#[derive(Debug, Clone)]
struct RmFile {
    initial: u64,
    terminals: Vec<u64>,
    lines: Vec<Line>,
}

/// A cursor over one line of the file; columns are 1-based character counts.
struct Cursor<'a> {
    origin: &'a str,
    line: usize,
    chars: Vec<char>,
    i: usize,
    context: String,
}

impl<'a> Cursor<'a> {
    fn new(origin: &'a str, line: usize, text: &str, context: &str) -> Self {
        Cursor {
            origin,
            line,
            chars: text.chars().collect(),
            i: 0,
            context: context.to_string(),
        }
    }

    fn error_at(&self, i: usize, kind: ErrorKind, message: impl Into<String>) -> Error {
        Error::new(
            kind,
            self.origin,
            Some(Position {
                line: self.line,
                column: i + 1,
            }),
            Some(self.context.clone()),
            message,
        )
    }

    fn error(&self, message: impl Into<String>) -> Error {
        self.error_at(self.i, ErrorKind::ReferenceSyntax, message)
    }

    fn peek(&self) -> Option<char> {
        self.chars.get(self.i).copied()
    }

    /// What is at the cursor, for messages.
    fn found(&self) -> String {
        match self.peek() {
            None | Some('#') => "the end of the line".to_string(),
            Some(c) => format!("`{c}`"),
        }
    }

    fn skip_space(&mut self) {
        while matches!(self.peek(), Some(' ' | '\t')) {
            self.i += 1;
        }
    }

    fn expect(&mut self, c: char, what: &str) -> Result<(), Error> {
        self.skip_space();
        if self.peek() == Some(c) {
            self.i += 1;
            Ok(())
        } else {
            Err(self.error(format!("expected `{c}` {what}, found {}", self.found())))
        }
    }

    /// Only spaces and a `#` comment may follow.
    fn end(&mut self) -> Result<(), Error> {
        self.skip_space();
        match self.peek() {
            None | Some('#') => Ok(()),
            Some(_) => Err(self.error(format!(
                "unexpected {} (only a `#` comment may follow on this line)",
                self.found()
            ))),
        }
    }

    /// A state: a non-negative decimal integer.
    fn state(&mut self, what: &str) -> Result<u64, Error> {
        self.skip_space();
        let start = self.i;
        while self.peek().is_some_and(|c| c.is_ascii_digit()) {
            self.i += 1;
        }
        if start == self.i {
            let hint = if self.peek() == Some('-') {
                " (negative ids are not allowed: the reference uses -1 for its terminal state)"
            } else {
                ""
            };
            return Err(self.error(format!(
                "expected {what} (a non-negative integer), found {}{hint}",
                self.found()
            )));
        }
        let digits: String = self.chars[start..self.i].iter().collect();
        digits.parse().map_err(|_| {
            self.error_at(
                start,
                ErrorKind::ReferenceSyntax,
                format!("state {digits} is too large"),
            )
        })
    }

    /// A Python number literal: optional signs, digits with an optional fraction, an optional exponent.
    fn number(&mut self) -> Result<f64, Error> {
        self.skip_space();
        let start = self.i;
        let mut text = String::new();
        let mut negative = false;
        while let Some(c @ ('-' | '+')) = self.peek() {
            negative ^= c == '-';
            self.i += 1;
            self.skip_space();
        }
        let digits_start = self.i;
        while self
            .peek()
            .is_some_and(|c| c.is_ascii_digit() || c == '.' || c == 'e' || c == 'E' || c == '_')
            || (matches!(self.peek(), Some('+' | '-'))
                && matches!(self.chars.get(self.i.wrapping_sub(1)), Some('e' | 'E')))
        {
            if let Some(c) = self.peek()
                && c != '_'
            {
                text.push(c);
            }
            self.i += 1;
        }
        let value: Option<f64> = if text.starts_with(|c: char| c.is_ascii_digit() || c == '.') {
            text.parse().ok()
        } else {
            None
        };
        match value {
            Some(v) if v.is_finite() => Ok(if negative { -v } else { v }),
            Some(_) => Err(self.error_at(
                digits_start,
                ErrorKind::ReferenceSyntax,
                format!("the reward {text} is not a finite number"),
            )),
            None => {
                self.i = digits_start.max(start);
                Err(self.error(format!("expected a number, found {}", self.found())))
            }
        }
    }

    fn identifier(&mut self) -> String {
        let start = self.i;
        while self.peek().is_some_and(|c| c.is_ascii_alphanumeric() || c == '_') {
            self.i += 1;
        }
        self.chars[start..self.i].iter().collect()
    }
}

/// The reward-function classes of the reference's `reward_functions.py` that read the environment's
/// `info` dictionary, with what they read.
const NON_CONSTANT: [(&str, &str); 3] = [
    ("RewardControl", "info['reward_ctrl']"),
    ("RewardForward", "info['reward_run'] + info['reward_ctrl']"),
    ("RewardBackwards", "-info['reward_run'] + info['reward_ctrl']"),
];

/// Parses a quoted formula at the cursor.
fn formula(cur: &mut Cursor<'_>) -> Result<Dnf, Error> {
    cur.skip_space();
    let quote = match cur.peek() {
        Some(q @ ('\'' | '"')) => q,
        _ => {
            return Err(cur.error(format!(
                "expected the formula as a quoted string ('...'), found {}",
                cur.found()
            )));
        }
    };
    let open = cur.i;
    cur.i += 1;
    let content_start = cur.i;
    while cur.peek().is_some_and(|c| c != quote) {
        cur.i += 1;
    }
    if cur.peek().is_none() {
        return Err(cur.error_at(
            open,
            ErrorKind::ReferenceSyntax,
            format!("the formula's quote {quote} is not closed on this line"),
        ));
    }
    let content: Vec<char> = cur.chars[content_start..cur.i].to_vec();
    cur.i += 1;
    let at = |offset: usize, message: String| {
        cur.error_at(
            content_start + offset,
            ErrorKind::ReferenceSyntax,
            format!("formula: {message}"),
        )
    };
    if content.is_empty() {
        return Err(at(
            0,
            "the formula is empty (the reference's `evaluate_dnf` would take it as always true)".into(),
        ));
    }
    let mut disjuncts = Vec::new();
    let mut conjunct = Vec::new();
    let mut i = 0;
    loop {
        // One literal: `!`* then an atom.
        let mut negated = false;
        while content.get(i) == Some(&'!') {
            negated = !negated;
            i += 1;
        }
        let atom_start = i;
        while content
            .get(i)
            .is_some_and(|c| c.is_ascii_alphanumeric() || *c == '_')
        {
            i += 1;
        }
        let name: String = content[atom_start..i].iter().collect();
        let atom = match name.as_str() {
            "" => {
                let message = match content.get(i) {
                    None | Some('&' | '|') => {
                        "an empty proposition (the reference's `evaluate_dnf` takes an empty one as always \
                         true, since \"\" is in every string)"
                            .to_string()
                    }
                    Some(c) if c.is_whitespace() => {
                        "whitespace inside a formula (the reference would read \" a\" as a proposition named \
                         \" a\", which never holds): write `a&!b`"
                            .to_string()
                    }
                    Some('(' | ')') => {
                        "parentheses are not part of the format (a formula is a disjunction `|` of \
                         conjunctions `&` of literals `a`, `!a`, `True`, `False`)"
                            .to_string()
                    }
                    Some(c) => format!(
                        "unexpected `{c}` (a formula uses propositions, `!`, `&`, `|`, `True`, `False`)"
                    ),
                };
                return Err(at(i, message));
            }
            "True" => Atom::Const(true),
            "False" => Atom::Const(false),
            _ if name.chars().count() == 1 && name.chars().all(|c| c.is_ascii_alphabetic()) => {
                Atom::Prop(name.chars().next().unwrap_or('?'))
            }
            _ => {
                return Err(at(
                    atom_start,
                    format!(
                        "proposition \"{name}\" is not a single letter (the reference tests propositions as \
                         substrings of the string of true ones, so only single letters are unambiguous)"
                    ),
                ));
            }
        };
        conjunct.push(Literal { negated, atom });
        match content.get(i) {
            None => {
                disjuncts.push(conjunct);
                break;
            }
            Some('&') => i += 1,
            Some('|') => {
                disjuncts.push(std::mem::take(&mut conjunct));
                i += 1;
            }
            Some(c) if c.is_whitespace() => {
                return Err(at(
                    i,
                    "whitespace inside a formula (the reference would read \"a \" as a proposition named \"a \", \
                     which never holds): write `a&!b`"
                        .into(),
                ));
            }
            Some(c) => {
                return Err(at(
                    i,
                    format!("unexpected `{c}` after a literal (expected `&`, `|` or the end of the formula)"),
                ));
            }
        }
    }
    Ok(Dnf(disjuncts))
}

/// Parses the reward function and returns its constant reward.
fn reward_function(cur: &mut Cursor<'_>) -> Result<f64, Error> {
    cur.skip_space();
    let start = cur.i;
    let name = if cur.peek().is_some_and(|c| c.is_ascii_alphabetic() || c == '_') {
        cur.identifier()
    } else {
        String::new()
    };
    if name.is_empty() {
        return Err(cur.error(format!(
            "expected a reward function such as ConstantRewardFunction(1), found {}",
            cur.found()
        )));
    }
    if let Some((_, reads)) = NON_CONSTANT.iter().find(|(n, _)| *n == name) {
        return Err(cur.error_at(
            start,
            ErrorKind::UnknownRewardFunction,
            format!(
                "reward function `{name}` cannot be imported: it is not constant, it reads the environment's \
                 {reads} (only ConstantRewardFunction can be imported)"
            ),
        ));
    }
    if name != "ConstantRewardFunction" {
        return Err(cur.error_at(
            start,
            ErrorKind::UnknownRewardFunction,
            format!(
                "unknown reward function `{name}` (the reference defines ConstantRewardFunction, RewardControl, \
                 RewardForward and RewardBackwards; only ConstantRewardFunction can be imported)"
            ),
        ));
    }
    cur.expect('(', "after ConstantRewardFunction")?;
    let reward = cur.number()?;
    cur.skip_space();
    if cur.peek() == Some(',') {
        cur.i += 1;
    }
    cur.expect(')', "to close ConstantRewardFunction(...) (it takes one number)")?;
    Ok(reward)
}

/// Parses a whole file.
fn parse(src: &str, origin: &str) -> Result<RmFile, Error> {
    let lines: Vec<&str> = src.lines().collect();
    let missing = |line: usize, what: &str| {
        Error::new(
            ErrorKind::ReferenceSyntax,
            origin,
            Some(Position { line, column: 1 }),
            Some(what.to_string()),
            format!(
                "line {line} must hold the {what} (line 1: the initial state, line 2: the list of terminal states)"
            ),
        )
    };
    let first = lines.first().copied().unwrap_or("");
    let mut cur = Cursor::new(origin, 1, first, "initial state");
    if matches!(cur.chars.iter().find(|c| !c.is_whitespace()), None | Some('#')) {
        return Err(missing(1, "initial state"));
    }
    let initial = cur.state("the initial state")?;
    cur.end()?;

    let second = lines.get(1).copied().unwrap_or("");
    let mut cur = Cursor::new(origin, 2, second, "terminal states");
    if matches!(cur.chars.iter().find(|c| !c.is_whitespace()), None | Some('#')) {
        return Err(missing(2, "terminal states"));
    }
    cur.expect('[', "to open the list of terminal states, e.g. [2]")?;
    let mut terminals = Vec::new();
    loop {
        cur.skip_space();
        if cur.peek() == Some(']') {
            cur.i += 1;
            break;
        }
        let at = cur.i;
        let state = cur.state("a terminal state")?;
        if terminals.contains(&state) {
            return Err(cur.error_at(
                at,
                ErrorKind::ReferenceSyntax,
                format!("terminal state {state} is listed twice"),
            ));
        }
        terminals.push(state);
        cur.skip_space();
        match cur.peek() {
            Some(',') => cur.i += 1,
            Some(']') => {}
            _ => {
                return Err(cur.error(format!(
                    "expected `,` or `]` in the list of terminal states, found {}",
                    cur.found()
                )));
            }
        }
    }
    cur.end()?;
    if terminals.contains(&initial) {
        return Err(Error::new(
            ErrorKind::ReferenceSyntax,
            origin,
            Some(Position { line: 1, column: 1 }),
            Some("initial state".into()),
            format!(
                "the initial state {initial} is a terminal state (the reference would fail on the first step)"
            ),
        ));
    }

    let mut transitions = Vec::new();
    for (index, text) in lines.iter().enumerate().skip(2) {
        let mut cur = Cursor::new(origin, index + 1, text, "transition");
        // Blank and comment-only lines are skipped (the reference's `eval` fails on them).
        if matches!(cur.chars.iter().find(|c| !c.is_whitespace()), None | Some('#')) {
            continue;
        }
        cur.expect(
            '(',
            "to open a transition (u1, u2, 'formula', ConstantRewardFunction(r))",
        )?;
        let from = cur.state("the state u1")?;
        cur.expect(',', "after u1")?;
        let to = cur.state("the state u2")?;
        cur.context = format!("transition ({from}, {to})");
        cur.expect(',', "after u2")?;
        let formula = formula(&mut cur)?;
        cur.expect(',', "after the formula")?;
        let reward = reward_function(&mut cur)?;
        cur.skip_space();
        if cur.peek() == Some(',') {
            cur.i += 1;
        }
        cur.expect(')', "to close the transition (it has four elements)")?;
        cur.end()?;
        transitions.push(Line {
            from,
            to,
            formula,
            reward,
        });
    }
    Ok(RmFile {
        initial,
        terminals,
        lines: transitions,
    })
}

/// Where a transition leads.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Target {
    State(u64),
    /// A terminal state, by its id in the file.
    Terminal(u64),
}

/// One transition of a state after the semantics' merging, in priority order.
#[derive(Debug, Clone)]
struct Entry {
    target: Target,
    formula: Dnf,
    reward: f64,
}

fn text(value: impl Into<String>) -> Text {
    Text {
        value: value.into(),
        ordinal: None,
    }
}

fn phase_name(state: u64) -> String {
    format!("u{state}")
}

/// Parses a reference-format machine and maps it onto a [`MachineSpec`] (see FORMAT.md).
pub(crate) fn import(src: &str, origin: &str, options: &ImportOptions) -> Result<MachineSpec, Error> {
    let file = parse(src, origin)?;
    let is_terminal = |u: u64| file.terminals.contains(&u);

    // The non-terminal states: the initial one and every state a kept line mentions, sorted (the
    // reference sorts its state list, and value iteration sweeps it in that order).
    let mut states = vec![file.initial];
    let mut entries: Vec<(u64, Vec<Entry>)> = Vec::new();
    for line in &file.lines {
        if is_terminal(line.from) {
            continue; // the reference ignores transitions out of terminal states
        }
        let target = if is_terminal(line.to) {
            Target::Terminal(line.to)
        } else {
            Target::State(line.to)
        };
        for u in [Some(line.from), (!is_terminal(line.to)).then_some(line.to)]
            .into_iter()
            .flatten()
        {
            if !states.contains(&u) {
                states.push(u);
            }
        }
        let list = match entries.iter().position(|(u, _)| *u == line.from) {
            Some(i) => &mut entries[i].1,
            None => {
                entries.push((line.from, Vec::new()));
                let last = entries.len() - 1;
                &mut entries[last].1
            }
        };
        let same_key = |e: &Entry| match (e.target, target) {
            (Target::Terminal(_), Target::Terminal(_)) => true,
            (a, b) => a == b,
        };
        match (options.semantics, list.iter_mut().find(|e| same_key(e))) {
            (Semantics::Reference, Some(existing)) => {
                // `delta_u[u1][u2] = formula`: the later line replaces the earlier one in place.
                existing.formula = line.formula.clone();
                existing.reward = line.reward;
            }
            _ => list.push(Entry {
                target,
                formula: line.formula.clone(),
                reward: line.reward,
            }),
        }
    }
    states.sort_unstable();

    // Propositions, sorted: one Bool signal each.
    let mut props: Vec<char> = file
        .lines
        .iter()
        .flat_map(|l| l.formula.0.iter().flatten())
        .filter_map(|l| match l.atom {
            Atom::Prop(p) => Some(p),
            Atom::Const(_) => None,
        })
        .collect();
    props.sort_unstable();
    props.dedup();
    // Truth tables decide disjointness and coverage exactly; past 16 propositions the guards are kept in
    // their general (longer) form instead.
    let table = (props.len() <= 16).then(|| 1u32 << props.len());
    let disjoint = |a: &Dnf, b: &[&Dnf]| {
        table.is_some_and(|n| (0..n).all(|v| !(a.eval(&props, v) && b.iter().any(|f| f.eval(&props, v)))))
    };
    let covers = |fs: &[&Dnf]| table.is_some_and(|n| (0..n).all(|v| fs.iter().any(|f| f.eval(&props, v))));
    let paren = |s: String| if s.contains("||") { format!("({s})") } else { s };
    let none_of = |fs: &[&Dnf]| {
        let parts: Vec<String> = fs
            .iter()
            .map(|f| {
                let e = f.to_expr();
                if fs.len() > 1 && e.contains(' ') {
                    format!("({e})")
                } else {
                    e
                }
            })
            .collect();
        let joined = parts.join(" || ");
        if fs.len() == 1 && !joined.contains(' ') {
            format!("!{joined}")
        } else {
            format!("!({joined})")
        }
    };

    let mut phases = Vec::new();
    let mut terminals = Vec::new();
    // Names stay unique when the commented semantics keep two lines for the same pair of states.
    let mut used: Vec<String> = Vec::new();
    let mut unique = |name: String| {
        let mut candidate = name.clone();
        let mut k = 2;
        while used.contains(&candidate) {
            candidate = format!("{name}_{k}");
            k += 1;
        }
        used.push(candidate.clone());
        candidate
    };
    for &u in &states {
        let empty = Vec::new();
        let list = entries.iter().find(|(s, _)| *s == u).map_or(&empty, |(_, l)| l);
        let mut phase = PhaseSpec {
            name: text(phase_name(u)),
            terms: Vec::new(),
            transitions: Vec::new(),
            on_enter: 0.0,
            potential: None,
        };
        let mut earlier: Vec<&Dnf> = Vec::new();
        for entry in list {
            // The first matching transition wins: each guard excludes the earlier ones (dropped when the
            // truth table shows they cannot overlap, as in every file of the reference).
            let own = entry.formula.to_expr();
            let guard = if earlier.is_empty() || disjoint(&entry.formula, &earlier) {
                own
            } else {
                format!("{} && {}", paren(own), none_of(&earlier))
            };
            earlier.push(&entry.formula);
            match entry.target {
                Target::State(v) if v == u => {
                    if entry.reward != 0.0 {
                        let n = phase.terms.len();
                        phase.terms.push(TermSpec {
                            name: text(if n == 0 {
                                "self_loop".to_string()
                            } else {
                                format!("self_loop_{}", n + 1)
                            }),
                            weight: entry.reward,
                            expr: text(guard),
                        });
                    }
                }
                Target::State(v) => phase.transitions.push(TransitionSpec {
                    name: text(unique(format!("u{u}_to_u{v}"))),
                    to: text(phase_name(v)),
                    when: text(guard),
                    dwell: 1,
                    bonus: entry.reward,
                }),
                Target::Terminal(t) => terminals.push(TerminalSpec {
                    name: text(unique(format!("u{u}_to_u{t}"))),
                    kind: TerminalKind::Terminated,
                    when: text(guard),
                    reward: entry.reward,
                    phases: vec![text(phase_name(u))],
                }),
            }
        }
        // No matching transition: the reference's next state is its terminal id -1, the episode ends.
        if !covers(&earlier) {
            let reward = match options.semantics {
                Semantics::Reference => list
                    .iter()
                    .find(|e| matches!(e.target, Target::Terminal(_)))
                    .map_or(0.0, |e| e.reward),
                Semantics::AsCommented => 0.0,
            };
            terminals.push(TerminalSpec {
                name: text(format!("u{u}_no_match")),
                kind: TerminalKind::Terminated,
                when: text(if earlier.is_empty() {
                    "true".to_string()
                } else {
                    none_of(&earlier)
                }),
                reward,
                phases: vec![text(phase_name(u))],
            });
        }
        phases.push(phase);
    }

    Ok(MachineSpec {
        name: text(
            std::path::Path::new(origin)
                .file_stem()
                .and_then(|s| s.to_str())
                .unwrap_or("")
                .to_string(),
        ),
        signals: props
            .iter()
            .map(|p| (text(p.to_string()), SignalType::Bool))
            .collect(),
        initial: Some(text(phase_name(file.initial))),
        phases,
        fallbacks: Vec::new(),
        terminals,
        potential: None,
        shaping: options
            .automatic_shaping
            .map(|gamma| ShapingSpec::Automatic { gamma }),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dnf(text: &str) -> Result<Dnf, Error> {
        let line = format!("'{text}'");
        let mut cur = Cursor::new("t.txt", 3, &line, "transition");
        formula(&mut cur)
    }

    #[test]
    fn formulas_read_as_evaluate_dnf_reads_them() {
        let props = ['a', 'b', 'c'];
        // (formula, valuation bits a=1 b=2 c=4, value)
        let cases = [
            ("a&b|!c", 0b011, true),
            ("a&b|!c", 0b100, false),
            ("a&b|!c", 0b000, true),
            ("!!a", 0b001, true),
            ("!a&b", 0b010, true),
            ("True", 0, true),
            ("!True|False", 0b111, false),
            ("a|b|c", 0b100, true),
        ];
        for (text, valuation, value) in cases {
            assert_eq!(
                dnf(text).unwrap().eval(&props, valuation),
                value,
                "{text} {valuation:b}"
            );
        }
        assert_eq!(dnf("a&!b|c").unwrap().to_expr(), "(a && !b) || c");
        assert_eq!(dnf("!!a&True").unwrap().to_expr(), "a && true");
    }

    #[test]
    fn malformed_formulas_are_located() {
        let cases = [
            ("a&", 4, "an empty proposition"),
            ("|a", 2, "an empty proposition"),
            ("a & b", 3, "whitespace inside a formula"),
            ("(a|b)&c", 2, "parentheses"),
            ("ab", 2, "proposition \"ab\" is not a single letter"),
            ("a+b", 3, "unexpected `+` after a literal"),
        ];
        for (text, column, message) in cases {
            let e = dnf(text).unwrap_err();
            assert_eq!(e.column(), Some(column), "{text}: {e}");
            assert!(e.message().contains(message), "{text}: {e}");
        }
    }
}
