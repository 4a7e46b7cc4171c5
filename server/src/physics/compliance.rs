//! `NodeCompliance`: the columns of the step's inverse matrix `A⁻¹` for the
//! nodes the tool can touch, three per node (one per axis), kept for as
//! long as `A` is (a linear model at a fixed step size: for ever).
//!
//! A contact's normal and tangent directions are `u = Jᵀ d`, a weighted sum
//! of unit vectors at the few nodes the contact point spreads onto, so
//! `A⁻¹ u = Σ_k w_k Σ_axis d_axis A⁻¹ e_(j_k, axis)` is exact for any
//! weights and any direction with no solve at all: the wall may creep and
//! the tool slide under it while the contact update stays the exact inverse
//! (the per-contact columns of [`super::contact::LowRankUpdate`] drift
//! instead, and CG pays for it with iterations).
//!
//! Each column costs one solve when it is made. At build time every
//! touchable node is filled when they fit the memory budget
//! ([`NODE_COMPLIANCE_BUDGET`]); otherwise a node's columns are made the
//! first time a contact needs them, in the least recently used slot.
//! Storage is allocated once (zeroed, so the operating system maps it only
//! as slots fill); a step allocates nothing.

use crate::{Real, Vec3};

/// Most bytes the kept columns may take (three `n`-node vectors of f64
/// per kept node). The reference 468-node scene needs 16 MB for all of its
/// nodes; a 30k-node mesh keeps ~60 nodes at a time.
pub const NODE_COMPLIANCE_BUDGET: usize = 128 << 20;

const NONE: u32 = u32::MAX;

pub struct NodeCompliance {
    n: usize,
    /// The nodes contacts can spread onto (the collision surface's).
    touchable: Vec<u32>,
    /// Slot of each node's columns, or `NONE`.
    slot_of: Vec<u32>,
    /// Node held by each slot, or `NONE`.
    node_of: Vec<u32>,
    /// When each slot was last asked for (a counter of [`Self::ensure`]
    /// calls), for eviction.
    last_used: Vec<u64>,
    clock: u64,
    /// Slot `s`, axis `a`: `columns[((3 s + a) n + i) · 3 + c]` is component
    /// `c` of node `i` of `A⁻¹ e_(node, a)`.
    columns: Vec<Real>,
    /// The matrix generation the columns belong to.
    generation: Option<u64>,
    unit: Vec<Vec3>,
    out: Vec<Vec3>,
    /// Columns solved for in the last [`Self::ensure`] (statistics, tests).
    pub computed: usize,
}

impl NodeCompliance {
    /// Storage for the columns of `touchable` nodes of an `n`-node system,
    /// as many as [`NODE_COMPLIANCE_BUDGET`] allows.
    pub fn new(n: usize, touchable: &[usize]) -> Self {
        Self::with_budget(n, touchable, NODE_COMPLIANCE_BUDGET)
    }

    /// As [`Self::new`] with a memory budget of `bytes`.
    pub fn with_budget(n: usize, touchable: &[usize], bytes: usize) -> Self {
        let per_node = 3 * n * 3 * std::mem::size_of::<Real>();
        let capacity = touchable.len().min(bytes / per_node.max(1));
        NodeCompliance {
            n,
            touchable: touchable.iter().map(|&j| j as u32).collect(),
            slot_of: vec![NONE; n],
            node_of: vec![NONE; capacity],
            last_used: vec![0; capacity],
            clock: 0,
            columns: vec![0.0; capacity * 3 * n * 3],
            generation: None,
            unit: vec![Vec3::zeros(); n],
            out: vec![Vec3::zeros(); n],
            computed: 0,
        }
    }

    /// Slots for nodes' columns.
    pub fn capacity(&self) -> usize {
        self.node_of.len()
    }

    /// Whether every touchable node fits at once (then [`Self::fill`]
    /// makes them all and no contact ever waits for a solve).
    pub fn holds_all(&self) -> bool {
        self.capacity() == self.touchable.len()
    }

    /// Makes the columns of every touchable node for matrix generation
    /// `generation` (`solve(r, z)`: `z ← A⁻¹ r`), when they all fit.
    pub fn fill(&mut self, generation: u64, solve: impl FnMut(&[Vec3], &mut [Vec3])) {
        if !self.holds_all() {
            return;
        }
        let nodes = std::mem::take(&mut self.touchable);
        self.ensure(&nodes, generation, solve);
        self.touchable = nodes;
    }

    /// Makes sure `nodes` (distinct) have their columns for `generation`,
    /// solving for those that lack them in slots the others do not use;
    /// false if they do not all fit.
    pub fn ensure(
        &mut self,
        nodes: &[u32],
        generation: u64,
        mut solve: impl FnMut(&[Vec3], &mut [Vec3]),
    ) -> bool {
        self.computed = 0;
        if nodes.len() > self.capacity() {
            return false;
        }
        if self.generation != Some(generation) {
            for &j in &self.node_of {
                if j != NONE {
                    self.slot_of[j as usize] = NONE;
                }
            }
            self.node_of.fill(NONE);
            self.generation = Some(generation);
        }
        self.clock += 1;
        for &j in nodes {
            let s = self.slot_of[j as usize];
            if s != NONE {
                self.last_used[s as usize] = self.clock;
            }
        }
        for &j in nodes {
            if self.slot_of[j as usize] != NONE {
                continue;
            }
            // A free slot, else the least recently used one not asked for now.
            let s = (0..self.capacity())
                .filter(|&s| self.node_of[s] == NONE || self.last_used[s] < self.clock)
                .min_by_key(|&s| (self.node_of[s] != NONE, self.last_used[s]))
                .expect("capacity checked");
            let old = self.node_of[s];
            if old != NONE {
                self.slot_of[old as usize] = NONE;
            }
            self.node_of[s] = j;
            self.slot_of[j as usize] = s as u32;
            self.last_used[s] = self.clock;
            for axis in 0..3 {
                self.unit.fill(Vec3::zeros());
                self.unit[j as usize][axis] = 1.0;
                self.out.fill(Vec3::zeros());
                solve(&self.unit, &mut self.out);
                let base = (3 * s + axis) * self.n * 3;
                for (i, v) in self.out.iter().enumerate() {
                    self.columns[base + 3 * i..base + 3 * i + 3].copy_from_slice(v.as_slice());
                }
                self.computed += 1;
            }
        }
        true
    }

    /// Whether node `j` has its columns.
    pub fn has(&self, j: u32) -> bool {
        self.slot_of[j as usize] != NONE
    }

    /// Column `A⁻¹ e_(j, axis)` as `n` triples (node `j` must be kept).
    #[inline]
    pub fn column(&self, j: u32, axis: usize) -> &[Real] {
        let s = self.slot_of[j as usize] as usize;
        let base = (3 * s + axis) * self.n * 3;
        &self.columns[base..base + 3 * self.n]
    }

    /// Entry `(A⁻¹)_{(i, a), (j, b)}`.
    #[inline]
    pub fn entry(&self, i: u32, a: usize, j: u32, b: usize) -> Real {
        self.column(j, b)[3 * i as usize + a]
    }

    /// `z ← z + s A⁻¹ e_(j, axis)`.
    #[inline]
    pub fn add_column(&self, j: u32, axis: usize, s: Real, z: &mut [Vec3]) {
        for (zi, c) in z.iter_mut().zip(self.column(j, axis).chunks_exact(3)) {
            zi.x += s * c[0];
            zi.y += s * c[1];
            zi.z += s * c[2];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A diagonally dominant SPD "inverse" to read columns from: the solve
    /// here is multiplication by a known matrix, so each column is known.
    fn apply(r: &[Vec3], z: &mut [Vec3]) {
        let n = r.len();
        for i in 0..n {
            z[i] = r[i] * 2.0 + r[(i + 1) % n] * 0.5 + r[(i + n - 1) % n] * 0.5;
        }
    }

    #[test]
    fn columns_are_the_solves_and_the_least_recently_used_slot_is_reused() {
        let n = 6;
        let touchable: Vec<usize> = (0..n).collect();
        // Room for two nodes only.
        let mut c = NodeCompliance::with_budget(n, &touchable, 2 * 3 * n * 3 * 8);
        assert_eq!(c.capacity(), 2);
        assert!(!c.holds_all());
        assert!(c.ensure(&[1, 4], 7, apply));
        assert_eq!(c.computed, 6);
        assert_eq!(c.entry(1, 0, 1, 0), 2.0);
        assert_eq!(c.entry(2, 1, 1, 1), 0.5);
        assert_eq!(c.entry(2, 0, 1, 1), 0.0);
        // Asked again: nothing solved.
        assert!(c.ensure(&[4, 1], 7, apply));
        assert_eq!(c.computed, 0);
        // Node 4 asked alone, then node 5: node 1 (older) gives way.
        assert!(c.ensure(&[4], 7, apply));
        assert!(c.ensure(&[5], 7, apply));
        assert!(c.has(4) && c.has(5) && !c.has(1));
        assert_eq!(c.entry(0, 2, 5, 2), 0.5);
        // Three at once do not fit; a new generation drops everything.
        assert!(!c.ensure(&[0, 1, 2], 7, apply));
        assert!(c.ensure(&[0], 8, apply));
        assert!(!c.has(4) && !c.has(5) && c.has(0));
        let mut z = vec![Vec3::zeros(); n];
        c.add_column(0, 1, 2.0, &mut z);
        assert_eq!(z[0], Vec3::new(0.0, 4.0, 0.0));
        assert_eq!(z[1], Vec3::new(0.0, 1.0, 0.0));
        assert_eq!(z[n - 1], Vec3::new(0.0, 1.0, 0.0));
    }
}
