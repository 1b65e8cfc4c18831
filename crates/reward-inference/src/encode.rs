//! The SAT encoding of "a machine of `n` states explains the prefix tree", after Xu et al. (ICAPS 2020),
//! solved with batsat.
//!
//! Variables, for states p, q < n, label sets s that occur, outputs w that occur and the prefix tree's
//! inner nodes v (those with an edge out; leaves need no state):
//! - `d(p, s, q)`: reading s in p leads to q; exactly one q per (p, s);
//! - `o(p, s, w)`: reading s in p outputs w (a reward symbol and whether the episode ends); at most one;
//! - `x(v, q)`: the machine is in q after the prefix v; exactly one q per v, and `x(root, 0)`;
//! - with symmetry breaking, `y(v, q)`: some inner node up to v (breadth first) is in q.
//!
//! With [`crate::InferenceOptions::stay_on_empty`], `d(p, {}, p)` for every p.
//!
//! Clauses, for each edge v -s/w-> c: `x(v, p) -> o(p, s, w)`, and when c is an inner node,
//! `x(v, p) & d(p, s, q) -> x(c, q)`. Symmetry breaking numbers the states in the order in which the
//! tree, read breadth first, first visits them: node number i can only be in a state q <= i, and
//! `x(v, q) -> y(v - 1, q - 1)` (state q is first visited after state q - 1), with `y` defined by
//! `y(v, q) <-> y(v - 1, q) | x(v, q)`. Every machine has exactly one such numbering, so this removes
//! the n! copies of each candidate without removing any machine. Nodes that the episodes tell apart
//! (see `clique`) get `!x(u, q) | !x(v, q)` for every pair and state.

use std::cell::Cell;
use std::time::{Duration, Instant};

use batsat::{Callbacks, ClauseKind, Lit, SolverInterface, lbool};

use crate::sample::Sample;

/// One size tried: its encoding's size, what the solver found, and how long it took.
#[derive(Debug, Clone, PartialEq)]
pub struct Attempt {
    /// The number of states tried.
    pub states: usize,
    /// `Some(true)`: a machine of this size explains the episodes; `Some(false)`: none does; `None`: a
    /// limit ran out first.
    pub satisfiable: Option<bool>,
    /// Variables of the encoding.
    pub variables: u32,
    /// Clauses of the encoding.
    pub clauses: u64,
    /// Conflicts the solver analysed (each gives it a learnt clause); a conflict without any decision,
    /// which ends the search, is not counted. [`crate::InferenceOptions::conflict_limit`] counts the
    /// same.
    pub conflicts: u64,
    /// Wall-clock time: building the encoding and solving it.
    pub duration: Duration,
}

/// What the solver says about one size.
pub(crate) enum Solved {
    /// `targets[p * label_sets + s]`: the state reading label set s in state p leads to.
    Sat {
        targets: Vec<usize>,
    },
    Unsat,
    Stopped,
}

/// The solver's callbacks: counts conflicts and stops at the deadline or the conflict budget.
struct Budget {
    deadline: Option<Instant>,
    conflicts_left: Option<u64>,
    conflicts: u64,
    /// `stop` is called very often; the clock is read on every 64th call.
    calls: Cell<u32>,
    /// Once the deadline has passed, `stop` says so on every call: the solver asks again between
    /// restarts and goes on searching if told no.
    expired: Cell<bool>,
}

impl Callbacks for Budget {
    fn on_new_clause(&mut self, _clause: &[Lit], kind: ClauseKind) {
        if kind == ClauseKind::Learnt {
            self.conflicts += 1;
        }
    }

    fn stop(&self) -> bool {
        if self.conflicts_left.is_some_and(|left| self.conflicts >= left) {
            return true;
        }
        if self.expired.get() {
            return true;
        }
        let calls = self.calls.get().wrapping_add(1);
        self.calls.set(calls);
        if calls.is_multiple_of(64) && self.deadline.is_some_and(|d| Instant::now() >= d) {
            self.expired.set(true);
        }
        self.expired.get()
    }
}

type Solver = batsat::Solver<Budget>;

fn new_lit(solver: &mut Solver) -> Lit {
    Lit::new(solver.new_var_default(), true)
}

/// Adds one clause; `buffer` is reused between calls.
fn clause(solver: &mut Solver, clauses: &mut u64, buffer: &mut Vec<Lit>, lits: &[Lit]) {
    buffer.clear();
    buffer.extend_from_slice(lits);
    *clauses += 1;
    // `false` only says the formula is already unsatisfiable; solving then reports it.
    let _ = solver.add_clause_reuse(buffer);
}

/// Pairwise at-most-one.
fn at_most_one(solver: &mut Solver, clauses: &mut u64, buffer: &mut Vec<Lit>, lits: &[Lit]) {
    for (i, &a) in lits.iter().enumerate() {
        for &b in &lits[i + 1..] {
            clause(solver, clauses, buffer, &[!a, !b]);
        }
    }
}

/// Encodes and solves for `n` states, within the deadline and the conflicts left.
pub(crate) fn solve(
    sample: &Sample,
    n: usize,
    symmetry_breaking: bool,
    stays: Option<usize>,
    apart: &[usize],
    deadline: Option<Instant>,
    conflicts_left: Option<u64>,
) -> (Solved, Attempt) {
    let start = Instant::now();
    let budget = Budget {
        deadline,
        conflicts_left,
        conflicts: 0,
        calls: Cell::new(0),
        expired: Cell::new(false),
    };
    let mut solver = Solver::new(Default::default(), budget);
    let mut clauses = 0u64;
    let mut buffer = Vec::new();
    let sets = sample.label_sets.len();
    let outs = sample.outputs.len();
    let tree = &sample.tree;

    // d(p, s, q) at (p * sets + s) * n + q, exactly one q.
    let d: Vec<Lit> = (0..n * sets * n).map(|_| new_lit(&mut solver)).collect();
    for ps in 0..n * sets {
        let row = &d[ps * n..(ps + 1) * n];
        clause(&mut solver, &mut clauses, &mut buffer, row);
        at_most_one(&mut solver, &mut clauses, &mut buffer, row);
    }
    // The label set that never changes state: d(p, s, p).
    if let Some(s) = stays {
        for p in 0..n {
            clause(
                &mut solver,
                &mut clauses,
                &mut buffer,
                &[d[(p * sets + s) * n + p]],
            );
        }
    }
    // o(p, s, w) at (p * sets + s) * outs + w, at most one w.
    let o: Vec<Lit> = (0..n * sets * outs).map(|_| new_lit(&mut solver)).collect();
    for ps in 0..n * sets {
        at_most_one(
            &mut solver,
            &mut clauses,
            &mut buffer,
            &o[ps * outs..(ps + 1) * outs],
        );
    }

    // Inner nodes in breadth-first order (the tree is numbered so), each with its possible states.
    let inner: Vec<usize> = (0..tree.nodes()).filter(|&v| !tree.edges[v].is_empty()).collect();
    let mut inner_index = vec![usize::MAX; tree.nodes()];
    for (i, &v) in inner.iter().enumerate() {
        inner_index[v] = i;
    }
    // x[i][q]: None where the state is impossible (the root is in 0; with symmetry breaking inner node
    // number i is in a state <= i).
    let x: Vec<Vec<Option<Lit>>> = inner
        .iter()
        .enumerate()
        .map(|(i, _)| {
            (0..n)
                .map(|q| {
                    let possible = if i == 0 {
                        q == 0
                    } else {
                        !symmetry_breaking || q <= i
                    };
                    possible.then(|| new_lit(&mut solver))
                })
                .collect()
        })
        .collect();
    for row in &x {
        let lits: Vec<Lit> = row.iter().flatten().copied().collect();
        clause(&mut solver, &mut clauses, &mut buffer, &lits);
        at_most_one(&mut solver, &mut clauses, &mut buffer, &lits);
    }

    // The runs: outputs and successors along every edge.
    for (i, &v) in inner.iter().enumerate() {
        for edge in &tree.edges[v] {
            let s = edge.label_set;
            let child = inner_index[edge.child];
            for p in 0..n {
                let Some(xp) = x[i][p] else { continue };
                clause(
                    &mut solver,
                    &mut clauses,
                    &mut buffer,
                    &[!xp, o[(p * sets + s) * outs + edge.output]],
                );
                if child == usize::MAX {
                    continue; // a leaf: its state does not matter
                }
                for q in 0..n {
                    let dq = d[(p * sets + s) * n + q];
                    match x[child][q] {
                        Some(xq) => clause(&mut solver, &mut clauses, &mut buffer, &[!xp, !dq, xq]),
                        None => clause(&mut solver, &mut clauses, &mut buffer, &[!xp, !dq]),
                    }
                }
            }
        }
    }

    // Nodes the episodes tell apart never share a state.
    for (k, &u) in apart.iter().enumerate() {
        for &v in &apart[k + 1..] {
            let (i, j) = (inner_index[u], inner_index[v]);
            if i == usize::MAX || j == usize::MAX {
                continue;
            }
            for (a, b) in x[i].iter().zip(&x[j]) {
                if let (Some(a), Some(b)) = (*a, *b) {
                    clause(&mut solver, &mut clauses, &mut buffer, &[!a, !b]);
                }
            }
        }
    }

    // Breadth-first numbering of the states by their first visit.
    if symmetry_breaking && n > 1 {
        // y[i][q] for q >= 1 (state 0 is visited at the root): some inner node <= i is in q.
        let y: Vec<Vec<Option<Lit>>> = (0..inner.len())
            .map(|i| {
                (0..n)
                    .map(|q| (q >= 1 && q <= i).then(|| new_lit(&mut solver)))
                    .collect()
            })
            .collect();
        for i in 0..inner.len() {
            for q in 1..n {
                let Some(yiq) = y[i][q] else { continue };
                let earlier = if i > 0 { y[i - 1][q] } else { None };
                let here = x[i][q];
                // y(i, q) -> y(i - 1, q) | x(i, q), and both of those -> y(i, q).
                let mut because: Vec<Lit> = vec![!yiq];
                because.extend(earlier);
                because.extend(here);
                clause(&mut solver, &mut clauses, &mut buffer, &because);
                for lit in earlier.into_iter().chain(here) {
                    clause(&mut solver, &mut clauses, &mut buffer, &[!lit, yiq]);
                }
            }
            // x(i, q) -> y(i - 1, q - 1) for q >= 2.
            for q in 2..n {
                let Some(xiq) = x[i][q] else { continue };
                match (i > 0).then(|| y[i - 1][q - 1]).flatten() {
                    Some(prev) => clause(&mut solver, &mut clauses, &mut buffer, &[!xiq, prev]),
                    None => clause(&mut solver, &mut clauses, &mut buffer, &[!xiq]),
                }
            }
        }
    }

    let result = solver.solve_limited(&[]);
    let solved = if result == lbool::TRUE {
        let targets = (0..n * sets)
            .map(|ps| {
                (0..n)
                    .find(|&q| solver.value_lit(d[ps * n + q]) == lbool::TRUE)
                    .unwrap_or(ps / sets)
            })
            .collect();
        Solved::Sat { targets }
    } else if result == lbool::FALSE {
        Solved::Unsat
    } else {
        Solved::Stopped
    };
    let attempt = Attempt {
        states: n,
        satisfiable: match solved {
            Solved::Sat { .. } => Some(true),
            Solved::Unsat => Some(false),
            Solved::Stopped => None,
        },
        variables: solver.num_vars(),
        clauses,
        conflicts: solver.cb().conflicts,
        duration: start.elapsed(),
    };
    (solved, attempt)
}
