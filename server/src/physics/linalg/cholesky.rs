//! `SparseCholesky`: a sparse direct `L Lᵀ` factorisation of the implicit
//! system (faer, supernodal or simplicial as faer chooses), ordered by
//! whichever of faer's approximate minimum degree and our nested
//! dissection (`ordering.rs`) fills less for the mesh. The symbolic analysis is done once for the
//! mesh's pattern; a numeric factorisation reuses it, and a solve is two
//! triangular sweeps into preallocated scratch — no allocation per step.
//!
//! Used two ways: as a direct solver (`linear = "cholesky"`) where the
//! matrix is constant (linear models at a fixed step: factor once, then
//! only back-substitute), and as CG's preconditioner, where a factor of the
//! current or an earlier matrix makes CG converge in one or a few
//! iterations.

use super::{BlockCsr, FillOrdering};
use crate::{Real, Vec3};
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::perm::PermRef;
use faer::sparse::linalg::cholesky::{
    factorize_symbolic_cholesky, LltRef, SymbolicCholesky, SymmetricOrdering,
};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{Conj, MatMut, Par, Side};
use std::time::Instant;

pub struct SparseCholesky {
    n3: usize,
    col_ptr: Vec<usize>,
    row_idx: Vec<usize>,
    /// The scalar matrix's values in CSC order, refilled from the blocks.
    values: Vec<Real>,
    symbolic: SymbolicCholesky<usize>,
    l_values: Vec<Real>,
    factor_scratch: MemBuffer,
    solve_scratch: MemBuffer,
    rhs: Vec<Real>,
    factored: bool,
    /// Wall time of the last numeric factorisation (s).
    pub factor_seconds: Real,
    /// Wall time of the symbolic analysis (s).
    pub analyse_seconds: Real,
    /// The fill-reducing ordering kept: `"amd"` or `"nested-dissection"`.
    pub ordering: &'static str,
}

impl std::fmt::Debug for SparseCholesky {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SparseCholesky")
            .field("dofs", &self.n3)
            .field("nnz_a_lower", &self.nnz_lower())
            .field("nnz_l", &self.l_values.len())
            .finish()
    }
}

impl SparseCholesky {
    /// Analyses `a`'s pattern (the lower triangle of the scalar matrix),
    /// keeping whichever ordering fills less.
    pub fn analyse(a: &BlockCsr) -> Result<Self, String> {
        Self::analyse_with(a, FillOrdering::Auto)
    }

    /// Analyses `a`'s pattern with the given fill-reducing ordering.
    pub fn analyse_with(a: &BlockCsr, choice: FillOrdering) -> Result<Self, String> {
        let t0 = Instant::now();
        let n = a.n();
        let n3 = 3 * n;
        // Column 3j + b holds rows 3i + r for every block (i, j) with i ≥ j
        // (lower triangle); the pattern is symmetric, so row j's block list
        // gives the column's blocks.
        let mut col_ptr = Vec::with_capacity(n3 + 1);
        let mut row_idx = Vec::new();
        col_ptr.push(0);
        for j in 0..n {
            for b in 0..3 {
                for k in a.diag_slot(j)..a.row(j).end {
                    let i = a.col(k);
                    for r in 0..3 {
                        if 3 * i + r >= 3 * j + b {
                            row_idx.push(3 * i + r);
                        }
                    }
                }
                col_ptr.push(row_idx.len());
            }
        }
        let values = vec![0.0; row_idx.len()];
        let sym = SymbolicSparseColMatRef::new_checked(n3, n3, &col_ptr, None, &row_idx);
        let failed = |e| format!("sparse Cholesky analysis failed: {e:?}");
        let amd = || {
            factorize_symbolic_cholesky(sym, Side::Lower, Default::default(), Default::default())
                .map_err(failed)
        };
        // Nested dissection of the node graph, each node's three dofs kept
        // together (see `ordering.rs`).
        let nd = || {
            let order = super::ordering::nested_dissection(a);
            let forward: Vec<usize> = order
                .iter()
                .flat_map(|&v| [3 * v, 3 * v + 1, 3 * v + 2])
                .collect();
            let mut inverse = vec![0; n3];
            for (k, &i) in forward.iter().enumerate() {
                inverse[i] = k;
            }
            factorize_symbolic_cholesky(
                sym,
                Side::Lower,
                SymmetricOrdering::Custom(PermRef::new_checked(&forward, &inverse, n3)),
                Default::default(),
            )
            .map_err(failed)
        };
        let (symbolic, ordering) = match choice {
            FillOrdering::Amd => (amd()?, "amd"),
            FillOrdering::NestedDissection => (nd()?, "nested-dissection"),
            // Kept when it fills less than AMD (it does on large shell-like
            // meshes, not on the reference tube).
            FillOrdering::Auto => {
                let (amd, nd) = (amd()?, nd()?);
                if nd.len_val() < amd.len_val() {
                    (nd, "nested-dissection")
                } else {
                    (amd, "amd")
                }
            }
        };
        let factor_scratch = MemBuffer::try_new(
            symbolic.factorize_numeric_llt_scratch::<Real>(Par::Seq, Default::default()),
        )
        .map_err(|_| {
            "sparse Cholesky: out of memory for the factorisation workspace".to_string()
        })?;
        let solve_scratch = MemBuffer::try_new(
            symbolic.solve_in_place_scratch::<Real>(1, Par::Seq),
        )
        .map_err(|_| "sparse Cholesky: out of memory for the solve workspace".to_string())?;
        let l_values = vec![0.0; symbolic.len_val()];
        Ok(SparseCholesky {
            n3,
            col_ptr,
            row_idx,
            values,
            symbolic,
            l_values,
            factor_scratch,
            solve_scratch,
            rhs: vec![0.0; n3],
            factored: false,
            factor_seconds: 0.0,
            analyse_seconds: t0.elapsed().as_secs_f64(),
            ordering,
        })
    }

    /// Non-zeros of the factor `L` (the fill, against [`Self::nnz_lower`]).
    pub fn nnz_l(&self) -> usize {
        self.l_values.len()
    }

    /// Non-zeros of the lower triangle of `A`.
    pub fn nnz_lower(&self) -> usize {
        self.row_idx.len()
    }

    pub fn is_factored(&self) -> bool {
        self.factored
    }

    /// Numeric factorisation of `a` (same pattern as analysed). Fails when
    /// `a` is not numerically positive definite.
    pub fn factor(&mut self, a: &BlockCsr) -> Result<(), String> {
        let t0 = Instant::now();
        let mut pos = 0;
        for j in 0..a.n() {
            for b in 0..3 {
                for k in a.diag_slot(j)..a.row(j).end {
                    let i = a.col(k);
                    // A(3i + r, 3j + b) = A_ij(r, b) = A_ji(b, r) (symmetric).
                    for r in 0..3 {
                        if 3 * i + r >= 3 * j + b {
                            self.values[pos] = a.values[k][(b, r)];
                            pos += 1;
                        }
                    }
                }
            }
        }
        let sym = SymbolicSparseColMatRef::new_checked(
            self.n3,
            self.n3,
            &self.col_ptr,
            None,
            &self.row_idx,
        );
        let mat = SparseColMatRef::new(sym, &self.values);
        self.factored = false;
        self.symbolic
            .factorize_numeric_llt::<Real>(
                &mut self.l_values,
                mat,
                Side::Lower,
                Default::default(),
                Par::Seq,
                MemStack::new(&mut self.factor_scratch),
                Default::default(),
            )
            .map_err(|e| format!("sparse Cholesky: matrix not positive definite ({e:?})"))?;
        self.factored = true;
        self.factor_seconds = t0.elapsed().as_secs_f64();
        Ok(())
    }

    /// `x ← A⁻¹ b` with the current factor.
    pub fn solve(&mut self, b: &[Vec3], x: &mut [Vec3]) {
        debug_assert!(self.factored);
        for (i, v) in b.iter().enumerate() {
            self.rhs[3 * i..3 * i + 3].copy_from_slice(v.as_slice());
        }
        let llt = LltRef::<'_, usize, Real>::new(&self.symbolic, &self.l_values);
        let rhs = MatMut::from_column_major_slice_mut(&mut self.rhs, self.n3, 1);
        llt.solve_in_place_with_conj(
            Conj::No,
            rhs,
            Par::Seq,
            MemStack::new(&mut self.solve_scratch),
        );
        for (i, v) in x.iter_mut().enumerate() {
            *v = Vec3::new(self.rhs[3 * i], self.rhs[3 * i + 1], self.rhs[3 * i + 2]);
        }
    }

    /// `B ← A⁻¹ B` in place for `B` of `columns` right-hand sides, column
    /// major (`3n` scalar rows each). For offline work with many
    /// right-hand sides (a reduced model's subspace iteration, its
    /// residual compliance): the supernodal sweeps then run as dense
    /// matrix–matrix products, reading the factor once per block instead
    /// of once per column — several times faster than `columns` calls of
    /// [`Self::solve`]. Allocates its workspace (not for the step).
    pub fn solve_block(&self, b: &mut [Real], columns: usize) -> Result<(), String> {
        debug_assert!(self.factored);
        if b.len() != self.n3 * columns {
            return Err(format!(
                "sparse Cholesky: a block of {} values is not {columns} columns of {}",
                b.len(),
                self.n3
            ));
        }
        let mut scratch = MemBuffer::try_new(
            self.symbolic
                .solve_in_place_scratch::<Real>(columns, Par::Seq),
        )
        .map_err(|_| "sparse Cholesky: out of memory for the solve workspace".to_string())?;
        let llt = LltRef::<'_, usize, Real>::new(&self.symbolic, &self.l_values);
        let rhs = MatMut::from_column_major_slice_mut(b, self.n3, columns);
        llt.solve_in_place_with_conj(Conj::No, rhs, Par::Seq, MemStack::new(&mut scratch));
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Mat3;

    #[test]
    fn solves_a_block_system_exactly() {
        let n = 5;
        let edges = [[0, 1], [1, 2], [2, 3], [3, 4], [0, 4], [1, 3]];
        let mut a = BlockCsr::from_edges(n, &edges);
        for i in 0..n {
            let d = a.diag_slot(i);
            a.values[d] = Mat3::new(8.0, 1.0, 0.5, 1.0, 9.0, 0.2, 0.5, 0.2, 7.0);
        }
        for &[i, j] in &edges {
            let blk = Mat3::new(-1.0, 0.3, 0.0, 0.1, -1.2, 0.4, 0.0, 0.2, -0.9);
            let (s, t) = (a.slot(i, j).unwrap(), a.slot(j, i).unwrap());
            a.values[s] = blk;
            a.values[t] = blk.transpose();
        }
        let x: Vec<Vec3> = (0..n)
            .map(|i| Vec3::new(i as Real, -1.0, 0.5 * i as Real))
            .collect();
        let mut b = vec![Vec3::zeros(); n];
        a.mul(&x, &mut b);
        let mut ch = SparseCholesky::analyse(&a).unwrap();
        ch.factor(&a).unwrap();
        let mut y = vec![Vec3::zeros(); n];
        ch.solve(&b, &mut y);
        for (p, q) in x.iter().zip(&y) {
            assert!((p - q).norm() < 1e-12, "{p} vs {q}");
        }
        // An indefinite matrix is refused, not factored into garbage.
        let d = a.diag_slot(2);
        a.values[d] = -Mat3::identity();
        assert!(ch.factor(&a).is_err());
        assert!(!ch.is_factored());
    }

    #[test]
    fn nested_dissection_is_kept_on_a_long_tube_and_solves_exactly() {
        // The shipped 8k-node tube's graph (48 around, 56 along, 2 through
        // the wall): nested dissection fills less than AMD here (on a flat
        // membrane graph of this size AMD still wins, and is kept), and
        // the factor under that ordering must still be exact.
        let mesh = crate::mesh::generate::tube_tet(&crate::mesh::generate::TubeSpec {
            inner_radius: 0.003,
            wall: 0.0006,
            length: 0.03,
            around: 48,
            along: 56,
            through: 2,
            bend_radius: None,
            order: 1,
        });
        let edges = mesh.edges();
        let n = mesh.nodes.len();
        let mut a = BlockCsr::from_edges(n, &edges);
        for i in 0..n {
            // Diagonally dominant whatever the node's degree.
            let degree = a.row(i).len() as Real;
            let d = a.diag_slot(i);
            a.values[d] = Mat3::new(2.0, 1.0, 0.5, 1.0, 3.0, 0.2, 0.5, 0.2, 1.0)
                + Mat3::identity() * (2.0 * degree);
        }
        for &[i, j] in &edges {
            let blk = Mat3::new(-1.0, 0.3, 0.0, 0.1, -1.2, 0.4, 0.0, 0.2, -0.9);
            let (s, t) = (a.slot(i, j).unwrap(), a.slot(j, i).unwrap());
            a.values[s] = blk;
            a.values[t] = blk.transpose();
        }
        let mut ch = SparseCholesky::analyse(&a).unwrap();
        assert_eq!(ch.ordering, "nested-dissection");
        ch.factor(&a).unwrap();
        let x: Vec<Vec3> = (0..n)
            .map(|i| Vec3::new((i % 7) as Real, -1.0, 0.01 * i as Real))
            .collect();
        let mut b = vec![Vec3::zeros(); n];
        a.mul(&x, &mut b);
        let mut y = vec![Vec3::zeros(); n];
        ch.solve(&b, &mut y);
        // Diagonally dominant, condition number ~10: round-off stays near 1e-12.
        for (p, q) in x.iter().zip(&y) {
            assert!((p - q).norm() < 1e-9, "{p} vs {q}");
        }
    }
}
