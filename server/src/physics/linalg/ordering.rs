//! Fill-reducing orderings for the sparse Cholesky factor: nested
//! dissection on the mesh's node graph.
//!
//! Why not only faer's approximate minimum degree: a vessel wall is a thin
//! shell, a graph that is two-dimensional at large scale. Minimum degree is
//! greedy and local; on such graphs its fill grows visibly faster than the
//! `O(n log n)` that nested dissection achieves (measured on the 100k-node
//! tube: nnz(L) / nnz(A) = 36 with AMD). Nested dissection cuts the graph
//! by a small separator, orders both halves recursively and the separator
//! last, so fill stays inside the halves and the separators' dense blocks.
//!
//! Separators come from level structures (George's automatic nested
//! dissection): breadth-first levels from a pseudo-peripheral node; any
//! one level separates the nodes before it from those after it, and the
//! smallest level near the middle is taken. It needs only the graph, so it
//! works for any mesh a scene loads, not just generated tubes; the caller
//! keeps whichever of this and AMD fills less.

use super::BlockCsr;

/// Which fill-reducing ordering a sparse Cholesky factor uses (`[solver]
/// ordering` in a scene).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum FillOrdering {
    /// Both analysed, the one with the smaller factor kept.
    #[default]
    Auto,
    /// faer's approximate minimum degree.
    Amd,
    /// [`nested_dissection`] of the node graph.
    NestedDissection,
}

/// Parts of at most this many nodes are not dissected further. Tuned on
/// the shipped tubes (8k and 100k nodes; 8 to 128 tried): smaller leaves
/// fill a little less.
const LEAF_NODES: usize = 8;

/// Only levels whose both sides hold at least this fraction of the part
/// are candidate separators: balance against separator size (0.2 to 0.4
/// tried; 0.2 filled least).
const MIN_SIDE: f64 = 0.2;

/// Node ordering by nested dissection of `a`'s block pattern: `order[k]`
/// is the node eliminated `k`-th.
pub fn nested_dissection(a: &BlockCsr) -> Vec<usize> {
    let n = a.n();
    let neighbours = |i: usize| a.row(i).map(move |k| a.col(k)).filter(move |&j| j != i);
    let mut order = Vec::with_capacity(n);
    // `part[i]` is the id of the part node `i` is in while it is open;
    // `usize::MAX` once ordered. Level numbers are scratch per BFS.
    let mut part = vec![0usize; n];
    let mut level = vec![usize::MAX; n];
    let mut next_part = 1usize;
    enum Task {
        Dissect(Vec<usize>),
        Emit(Vec<usize>),
    }
    let mut stack = vec![Task::Dissect((0..n).collect())];
    while let Some(task) = stack.pop() {
        let nodes = match task {
            Task::Emit(sep) => {
                for &v in &sep {
                    part[v] = usize::MAX;
                }
                order.extend(sep);
                continue;
            }
            Task::Dissect(nodes) => nodes,
        };
        if nodes.len() <= LEAF_NODES {
            for &v in &nodes {
                part[v] = usize::MAX;
            }
            order.extend(nodes);
            continue;
        }
        let id = part[nodes[0]];
        // Breadth-first levels inside the part, from `start`; returns the
        // nodes in visiting order and where each level begins.
        let bfs = |start: usize, level: &mut [usize]| -> (Vec<usize>, Vec<usize>) {
            let mut seen = vec![start];
            let mut bounds = vec![0];
            level[start] = 0;
            let mut head = 0;
            while head < seen.len() {
                let v = seen[head];
                if level[v] as isize != (bounds.len() - 1) as isize {
                    bounds.push(head);
                }
                head += 1;
                for w in neighbours(v) {
                    if part[w] == id && level[w] == usize::MAX {
                        level[w] = level[v] + 1;
                        seen.push(w);
                    }
                }
            }
            bounds.push(seen.len());
            (seen, bounds)
        };
        let reset = |seen: &[usize], level: &mut [usize]| {
            for &v in seen {
                level[v] = usize::MAX;
            }
        };
        // Pseudo-peripheral start: walk to the farthest node of smallest
        // degree until the eccentricity stops growing.
        let mut start = nodes[0];
        let (mut seen, mut bounds) = bfs(start, &mut level);
        for _ in 0..6 {
            let last = &seen[bounds[bounds.len() - 2]..];
            let far = *last
                .iter()
                .min_by_key(|&&v| neighbours(v).filter(|&w| part[w] == id).count())
                .expect("a level is never empty");
            reset(&seen, &mut level);
            let (s2, b2) = bfs(far, &mut level);
            let grew = b2.len() > bounds.len();
            start = far;
            seen = s2;
            bounds = b2;
            if !grew {
                break;
            }
        }
        let _ = start;
        if seen.len() < nodes.len() {
            // The part is disconnected: the reached component and the rest
            // are dissected on their own, no separator needed.
            let rest: Vec<usize> = nodes
                .iter()
                .copied()
                .filter(|&v| level[v] == usize::MAX)
                .collect();
            reset(&seen, &mut level);
            let comp = seen;
            for &v in &rest {
                part[v] = next_part;
            }
            next_part += 1;
            stack.push(Task::Dissect(rest));
            for &v in &comp {
                part[v] = next_part;
            }
            next_part += 1;
            stack.push(Task::Dissect(comp));
            continue;
        }
        let levels = bounds.len() - 1;
        if levels < 3 {
            reset(&seen, &mut level);
            for &v in &nodes {
                part[v] = usize::MAX;
            }
            order.extend(nodes);
            continue;
        }
        // The smallest level with enough on both sides (or, failing that,
        // the middle one).
        let total = seen.len() as f64;
        let mut best: Option<(usize, usize)> = None;
        for k in 1..levels - 1 {
            let before = bounds[k] as f64;
            let after = total - bounds[k + 1] as f64;
            if before >= MIN_SIDE * total && after >= MIN_SIDE * total {
                let size = bounds[k + 1] - bounds[k];
                if best.is_none_or(|(_, s)| size < s) {
                    best = Some((k, size));
                }
            }
        }
        let k = best.map(|(k, _)| k).unwrap_or_else(|| {
            (1..levels - 1)
                .find(|&k| bounds[k + 1] as f64 >= 0.5 * total)
                .unwrap_or(levels / 2)
        });
        // Thin the level to the nodes that touch the far side; the others
        // join the near side (they only border it and the level).
        let mut near = seen[..bounds[k]].to_vec();
        let mut sep = Vec::new();
        for &v in &seen[bounds[k]..bounds[k + 1]] {
            if neighbours(v).any(|w| part[w] == id && level[w] == k + 1) {
                sep.push(v);
            } else {
                near.push(v);
            }
        }
        let far = seen[bounds[k + 1]..].to_vec();
        reset(&seen, &mut level);
        for &v in &sep {
            part[v] = next_part;
        }
        next_part += 1;
        for &v in &far {
            part[v] = next_part;
        }
        next_part += 1;
        for &v in &near {
            part[v] = next_part;
        }
        next_part += 1;
        stack.push(Task::Emit(sep));
        stack.push(Task::Dissect(far));
        stack.push(Task::Dissect(near));
    }
    order
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid(nx: usize, ny: usize) -> BlockCsr {
        let id = |i: usize, j: usize| i * ny + j;
        let mut edges = Vec::new();
        for i in 0..nx {
            for j in 0..ny {
                if i + 1 < nx {
                    edges.push([id(i, j), id(i + 1, j)]);
                }
                if j + 1 < ny {
                    edges.push([id(i, j), id(i, j + 1)]);
                }
                if i + 1 < nx && j + 1 < ny {
                    edges.push([id(i, j), id(i + 1, j + 1)]);
                }
            }
        }
        BlockCsr::from_edges(nx * ny, &edges)
    }

    #[test]
    fn is_a_permutation_also_of_disconnected_graphs() {
        // Two grids side by side with no edge between them, plus isolated nodes.
        let a = grid(20, 30);
        let mut edges = Vec::new();
        for i in 0..a.n() {
            for k in a.row(i) {
                let j = a.col(k);
                if j > i {
                    edges.push([i, j]);
                    edges.push([i + a.n(), j + a.n()]);
                }
            }
        }
        let n = 2 * a.n() + 5;
        let b = BlockCsr::from_edges(n, &edges);
        let order = nested_dissection(&b);
        let mut seen = vec![false; n];
        for &v in &order {
            assert!(!seen[v], "node {v} ordered twice");
            seen[v] = true;
        }
        assert_eq!(order.len(), n);
    }

    #[test]
    fn separators_come_after_the_parts_they_separate() {
        // In a nested-dissection order of a grid, the last-ordered nodes form
        // the top separator: removing them disconnects the graph.
        let a = grid(40, 40);
        let order = nested_dissection(&a);
        let mut pos = vec![0; a.n()];
        for (k, &v) in order.iter().enumerate() {
            pos[v] = k;
        }
        // The top separator of a 40×40 grid is about one grid line.
        let top = 40;
        let cut = a.n() - top;
        let mut comp = vec![usize::MAX; a.n()];
        let mut count = 0;
        for s in 0..a.n() {
            if pos[s] >= cut || comp[s] != usize::MAX {
                continue;
            }
            count += 1;
            let mut q = vec![s];
            comp[s] = count;
            while let Some(v) = q.pop() {
                for k in a.row(v) {
                    let w = a.col(k);
                    if pos[w] < cut && comp[w] == usize::MAX {
                        comp[w] = count;
                        q.push(w);
                    }
                }
            }
        }
        assert!(count >= 2, "the last {top} nodes do not separate the grid");
    }
}
