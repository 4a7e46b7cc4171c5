//! Block incomplete Cholesky, IC(0): `A ≈ L Lᵀ` with `L` kept on the lower
//! half of `A`'s own block pattern (no fill). Factoring costs a few
//! matrix–vector products' worth of work; applying it costs about one. It
//! is worth it where `A` is constant (linear models at a fixed step), where
//! it is factored once: on the stiff, thin-walled vessel systems it cuts
//! CG iterations several-fold against block-Jacobi.

use super::BlockCsr;
use crate::{Mat3, Vec3};

#[derive(Debug, Clone)]
pub struct Ic0 {
    /// `L` on the lower blocks of the pattern (indices as in `A`).
    l: Vec<Mat3>,
    /// `L_ii⁻¹` per row.
    diag_inv: Vec<Mat3>,
}

impl Ic0 {
    pub fn new(n: usize, nnz: usize) -> Self {
        Ic0 {
            l: vec![Mat3::zeros(); nnz],
            diag_inv: vec![Mat3::identity(); n],
        }
    }

    /// Factors `a`. Returns false (and leaves the factor unusable) when a
    /// pivot is not positive definite, which IC(0) can meet even on SPD
    /// matrices; callers then fall back to block-Jacobi.
    pub fn factor(&mut self, a: &BlockCsr) -> bool {
        // IC(0) of an elasticity matrix (not an M-matrix) can break down;
        // a growing diagonal shift (Manteuffel) restores it at the price of
        // a slightly weaker preconditioner.
        for shift in [0.0, 1e-3, 1e-2, 5e-2, 0.2] {
            if self.factor_shifted(a, shift) {
                return true;
            }
        }
        false
    }

    fn factor_shifted(&mut self, a: &BlockCsr, shift: crate::Real) -> bool {
        for i in 0..a.n() {
            let row = a.row(i);
            let d = a.diag_slot(i);
            // Off-diagonal blocks L_ij, j < i, in column order.
            for s in row.start..d {
                let j = a.col(s);
                let mut acc = a.values[s];
                // Σ_{m < j} L_im L_jmᵀ over the common lower columns.
                let (mut p, mut q) = (row.start, a.row(j).start);
                let (pe, qe) = (s, a.diag_slot(j));
                while p < pe && q < qe {
                    let (cp, cq) = (a.col(p), a.col(q));
                    if cp == cq {
                        acc -= self.l[p] * self.l[q].transpose();
                        p += 1;
                        q += 1;
                    } else if cp < cq {
                        p += 1;
                    } else {
                        q += 1;
                    }
                }
                self.l[s] = acc * self.diag_inv[j].transpose();
            }
            let mut dd = a.values[d] + Mat3::from_diagonal(&a.values[d].diagonal()) * shift;
            for s in row.start..d {
                dd -= self.l[s] * self.l[s].transpose();
            }
            let Some(chol) = nalgebra::Cholesky::new(dd) else {
                return false;
            };
            let lii = chol.l();
            let Some(inv) = lii.try_inverse() else {
                return false;
            };
            if !inv.iter().all(|v| v.is_finite()) {
                return false;
            }
            self.l[d] = lii;
            self.diag_inv[i] = inv;
        }
        true
    }

    /// `z ← (L Lᵀ)⁻¹ r`.
    pub fn apply(&self, a: &BlockCsr, r: &[Vec3], z: &mut [Vec3]) {
        // Forward: L y = r, y stored in z.
        for i in 0..a.n() {
            let mut acc = r[i];
            let d = a.diag_slot(i);
            for s in a.row(i).start..d {
                acc -= self.l[s] * z[a.col(s)];
            }
            z[i] = self.diag_inv[i] * acc;
        }
        // Backward: Lᵀ z = y, column-oriented over L's rows.
        for i in (0..a.n()).rev() {
            let zi = self.diag_inv[i].transpose() * z[i];
            z[i] = zi;
            let d = a.diag_slot(i);
            for s in a.row(i).start..d {
                z[a.col(s)] -= self.l[s].transpose() * zi;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exact_on_a_tree_pattern() {
        // On a chain (a tree), IC(0) has no dropped fill: it is exact.
        let n = 6;
        let edges: Vec<[usize; 2]> = (0..n - 1).map(|i| [i, i + 1]).collect();
        let mut a = BlockCsr::from_edges(n, &edges);
        for i in 0..n {
            let d = a.diag_slot(i);
            a.values[d] = Mat3::new(4.0, 1.0, 0.0, 1.0, 5.0, 0.5, 0.0, 0.5, 6.0);
        }
        for &[i, j] in &edges {
            let b = Mat3::new(-1.0, 0.2, 0.0, 0.1, -1.0, 0.0, 0.0, 0.3, -1.0);
            let (s, t) = (a.slot(i, j).unwrap(), a.slot(j, i).unwrap());
            a.values[s] = b;
            a.values[t] = b.transpose();
        }
        let mut ic = Ic0::new(n, a.nnz_blocks());
        assert!(ic.factor(&a));
        let x: Vec<Vec3> = (0..n).map(|i| Vec3::new(i as f64, 1.0, -2.0)).collect();
        let mut b = vec![Vec3::zeros(); n];
        a.mul(&x, &mut b);
        let mut y = vec![Vec3::zeros(); n];
        ic.apply(&a, &b, &mut y);
        for (p, q) in x.iter().zip(&y) {
            assert!((p - q).norm() < 1e-12, "{p} vs {q}");
        }
    }
}
