//! Prefix-tree nodes that the episodes tell apart pairwise: each needs a state of its own, so their
//! number bounds the machine's size from below (Heule & Verwer's clique bound for DFA identification,
//! 2010), and no two of them may share a state (redundant clauses that help the solver).

use crate::sample::Tree;

/// How many edge pairs the search may compare in all, so that it stays small beside the solving.
const WORK: u64 = 20_000_000;

/// Whether some sequence of label sets read from both `u` and `v` gives different outputs (rewards or
/// endings) on some step; `work` counts the edge pairs compared.
fn distinguishable(tree: &Tree, u: usize, v: usize, work: &mut u64) -> bool {
    let mut stack = vec![(u, v)];
    while let Some((a, b)) = stack.pop() {
        let (ea, eb) = (&tree.edges[a], &tree.edges[b]);
        let (mut i, mut j) = (0, 0);
        while i < ea.len() && j < eb.len() {
            *work += 1;
            match ea[i].label_set.cmp(&eb[j].label_set) {
                std::cmp::Ordering::Less => i += 1,
                std::cmp::Ordering::Greater => j += 1,
                std::cmp::Ordering::Equal => {
                    if ea[i].output != eb[j].output {
                        return true;
                    }
                    stack.push((ea[i].child, eb[j].child));
                    i += 1;
                    j += 1;
                }
            }
        }
    }
    false
}

/// How many nodes the clique is chosen among: those with the largest subtrees, which read the most
/// and so are the most likely to be told apart.
const CANDIDATES: usize = 256;

/// A set of inner nodes that are pairwise distinguishable, the larger of two greedy searches (each
/// within a fixed amount of work; both keep the root): one by degree in the conflict graph of the
/// nodes with the largest subtrees, one over all nodes in breadth-first order.
pub(crate) fn clique(tree: &Tree) -> Vec<usize> {
    let by_degree = by_degree(tree);
    let breadth_first = breadth_first(tree);
    if breadth_first.len() > by_degree.len() {
        breadth_first
    } else {
        by_degree
    }
}

/// Breadth first: a node joins when the episodes tell it apart from every member.
fn breadth_first(tree: &Tree) -> Vec<usize> {
    let mut members = vec![0];
    let mut work = 0u64;
    for v in 1..tree.nodes() {
        if tree.edges[v].is_empty() {
            continue;
        }
        if work > WORK {
            break;
        }
        if members.iter().all(|&m| distinguishable(tree, m, v, &mut work)) {
            members.push(v);
        }
    }
    members
}

/// The conflict graph over the candidates (the nodes with the largest subtrees), then a clique in it,
/// each step taking the candidate with the most neighbours among those still possible.
fn by_degree(tree: &Tree) -> Vec<usize> {
    // Subtree sizes: children are numbered after their parents.
    let mut size = vec![1u64; tree.nodes()];
    for v in (0..tree.nodes()).rev() {
        for e in &tree.edges[v] {
            size[v] += size[e.child];
        }
    }
    let mut candidates: Vec<usize> = (0..tree.nodes()).filter(|&v| !tree.edges[v].is_empty()).collect();
    candidates.sort_by_key(|&v| (std::cmp::Reverse(size[v]), v));
    candidates.truncate(CANDIDATES);
    let k = candidates.len();
    let mut apart = vec![vec![false; k]; k];
    let mut work = 0u64;
    'pairs: for i in 0..k {
        for j in i + 1..k {
            if work > WORK {
                break 'pairs;
            }
            let d = distinguishable(tree, candidates[i], candidates[j], &mut work);
            apart[i][j] = d;
            apart[j][i] = d;
        }
    }
    // The root (the largest subtree, so candidate 0) first, then greedily by degree.
    let mut members = vec![0usize];
    let mut possible: Vec<usize> = (1..k).filter(|&j| apart[0][j]).collect();
    while !possible.is_empty() {
        let degree = |i: usize| possible.iter().filter(|&&j| apart[i][j]).count();
        let (best, _) = possible
            .iter()
            .map(|&i| (i, degree(i)))
            .max_by_key(|&(i, d)| (d, std::cmp::Reverse(i)))
            .unwrap_or((possible[0], 0));
        members.push(best);
        possible.retain(|&j| j != best && apart[best][j]);
    }
    members.into_iter().map(|i| candidates[i]).collect()
}
