//! Fixed nodes, projected out of the system: their constrained components
//! get zero rows and columns and a unit diagonal in the implicit matrix,
//! zero right-hand side and zero velocity. Never huge penalties.

use crate::Vec3;

/// Which components of which nodes are fixed.
#[derive(Debug, Clone)]
pub struct FixedNodes {
    /// Per node, 1 for a free component and 0 for a fixed one.
    free: Vec<Vec3>,
    /// Nodes with at least one fixed component, sorted.
    constrained: Vec<usize>,
}

impl FixedNodes {
    pub fn none(n: usize) -> Self {
        FixedNodes {
            free: vec![Vec3::repeat(1.0); n],
            constrained: Vec::new(),
        }
    }

    /// Fixes the components with `axes[c] == true` of each node in `nodes`.
    pub fn fix(&mut self, nodes: &[usize], axes: [bool; 3]) {
        for &i in nodes {
            for c in 0..3 {
                if axes[c] {
                    self.free[i][c] = 0.0;
                }
            }
        }
        self.constrained = (0..self.free.len())
            .filter(|&i| self.free[i] != Vec3::repeat(1.0))
            .collect();
    }

    /// Per-node free-component masks.
    pub fn free(&self) -> &[Vec3] {
        &self.free
    }

    pub fn constrained(&self) -> &[usize] {
        &self.constrained
    }

    /// Number of fixed scalar components.
    pub fn fixed_dofs(&self) -> usize {
        self.constrained
            .iter()
            .map(|&i| self.free[i].iter().filter(|&&f| f == 0.0).count())
            .sum()
    }

    /// Zeroes the fixed components of a node vector.
    #[inline]
    pub fn project(&self, v: &mut [Vec3]) {
        for &i in &self.constrained {
            v[i].component_mul_assign(&self.free[i]);
        }
    }
}
