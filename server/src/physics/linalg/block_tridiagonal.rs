//! A symmetric block-tridiagonal matrix of 6×6 blocks and its direct
//! solve: the implicit step of a rod, whose nodes (a position and a
//! rotation each) couple only to their neighbours along it.
//!
//! Block Cholesky by Schur complements (the block Thomas algorithm):
//! `S₀ = D₀`, `Sᵢ = Dᵢ − Wᵢ₋₁ᵀ Wᵢ₋₁` with `Sᵢ = Lᵢ Lᵢᵀ` and
//! `Wᵢ = Lᵢ⁻¹ Cᵢ`, then a forward and a back substitution through the
//! triangles. O(n) in the number of nodes, about 700 flops a node (no
//! inverse is formed: forming Sᵢ⁻¹ made the solve a quarter of a rod's
//! step), and exact, so a rod needs no iterative solver.

use nalgebra::{Matrix6, Vector6};

use crate::Real;

/// `diag[i]` is the block of node `i`, `upper[i]` the one coupling node
/// `i` to `i + 1` (row `i`, column `i + 1`).
#[derive(Debug, Clone, Default)]
pub struct BlockTridiagonal {
    pub diag: Vec<Matrix6<Real>>,
    pub upper: Vec<Matrix6<Real>>,
    /// `Lᵢ` and `Wᵢ = Lᵢ⁻¹ Cᵢ` of the last factorisation.
    lower: Vec<Matrix6<Real>>,
    coupling: Vec<Matrix6<Real>>,
}

/// The factorisation met a Schur complement that is not positive
/// definite: the matrix is not, and the block's node is named.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct NotPositiveDefinite {
    pub node: usize,
}

impl BlockTridiagonal {
    /// A zero matrix of `n` nodes.
    pub fn zeros(n: usize) -> BlockTridiagonal {
        let mut m = BlockTridiagonal::default();
        m.resize(n);
        m
    }

    /// Zero blocks for `n` nodes, reusing the storage.
    pub fn resize(&mut self, n: usize) {
        self.diag.clear();
        self.diag.resize(n, Matrix6::zeros());
        self.upper.clear();
        self.upper.resize(n.saturating_sub(1), Matrix6::zeros());
        self.lower.resize(n, Matrix6::zeros());
        self.coupling.resize(n.saturating_sub(1), Matrix6::zeros());
    }

    pub fn nodes(&self) -> usize {
        self.diag.len()
    }

    /// `y = A x`.
    pub fn mul(&self, x: &[Vector6<Real>], y: &mut [Vector6<Real>]) {
        for i in 0..self.nodes() {
            y[i] = self.diag[i] * x[i];
        }
        for (i, c) in self.upper.iter().enumerate() {
            y[i] += c * x[i + 1];
            y[i + 1] += c.transpose() * x[i];
        }
    }

    /// Factorises the matrix and solves `A x = b` in place.
    pub fn solve(&mut self, b: &mut [Vector6<Real>]) -> Result<(), NotPositiveDefinite> {
        let n = self.nodes();
        for i in 0..n {
            let mut s = self.diag[i];
            if i > 0 {
                let w = &self.coupling[i - 1];
                s -= w.transpose() * w;
            }
            // Symmetrise what round-off left, so Cholesky sees the matrix.
            let s = (s + s.transpose()) * 0.5;
            let l = s
                .cholesky()
                .ok_or(NotPositiveDefinite { node: i })?
                .unpack();
            if i + 1 < n {
                self.coupling[i] = l
                    .solve_lower_triangular(&self.upper[i])
                    .ok_or(NotPositiveDefinite { node: i })?;
            }
            self.lower[i] = l;
        }
        // z = L⁻¹ y, with yᵢ = bᵢ − Wᵢ₋₁ᵀ zᵢ₋₁.
        for i in 0..n {
            if i > 0 {
                let carried = self.coupling[i - 1].transpose() * b[i - 1];
                b[i] -= carried;
            }
            self.lower[i].solve_lower_triangular_mut(&mut b[i]);
        }
        // xᵢ = Lᵢ⁻ᵀ (zᵢ − Wᵢ xᵢ₊₁).
        for i in (0..n).rev() {
            if i + 1 < n {
                let carried = self.coupling[i] * b[i + 1];
                b[i] -= carried;
            }
            self.lower[i].tr_solve_lower_triangular_mut(&mut b[i]);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::DMatrix;

    /// A random SPD block-tridiagonal matrix against nalgebra's dense LU.
    #[test]
    fn solves_what_a_dense_factorisation_solves() {
        let n = 7;
        let mut seed = 12345u64;
        let mut rnd = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as Real / (1u64 << 53) as Real - 0.5
        };
        let mut a = BlockTridiagonal::zeros(n);
        for i in 0..n {
            let r = Matrix6::from_fn(|_, _| rnd());
            a.diag[i] = r * r.transpose() + Matrix6::identity() * 6.0;
        }
        for c in a.upper.iter_mut() {
            *c = Matrix6::from_fn(|_, _| rnd());
        }
        let mut dense = DMatrix::zeros(6 * n, 6 * n);
        for i in 0..n {
            dense.view_mut((6 * i, 6 * i), (6, 6)).copy_from(&a.diag[i]);
        }
        for (i, c) in a.upper.iter().enumerate() {
            dense.view_mut((6 * i, 6 * i + 6), (6, 6)).copy_from(c);
            dense
                .view_mut((6 * i + 6, 6 * i), (6, 6))
                .copy_from(&c.transpose());
        }
        let b: Vec<Vector6<Real>> = (0..n).map(|_| Vector6::from_fn(|_, _| rnd())).collect();
        let mut y = vec![Vector6::zeros(); n];
        a.mul(&b, &mut y);
        let mut x = b.clone();
        a.solve(&mut x).unwrap();
        let flat =
            nalgebra::DVector::from_iterator(6 * n, b.iter().flat_map(|v| v.iter().copied()));
        let reference = dense.clone().lu().solve(&flat).unwrap();
        let product = &dense * &flat;
        for i in 0..6 * n {
            // Well-conditioned (diagonal shift 6): agreement to 1e-12.
            assert!((x[i / 6][i % 6] - reference[i]).abs() < 1e-12);
            assert!((y[i / 6][i % 6] - product[i]).abs() < 1e-12);
        }
    }

    #[test]
    fn an_indefinite_matrix_is_refused_at_its_node() {
        let mut a = BlockTridiagonal::zeros(3);
        for d in a.diag.iter_mut() {
            *d = Matrix6::identity();
        }
        a.diag[2][(4, 4)] = -1.0;
        let mut b = vec![Vector6::zeros(); 3];
        assert_eq!(a.solve(&mut b), Err(NotPositiveDefinite { node: 2 }));
    }
}
