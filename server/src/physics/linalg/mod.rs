//! Sparse linear algebra on the mesh's edge graph: a block-sparse (3×3)
//! symmetric matrix whose pattern is fixed at build time, and the
//! preconditioned conjugate-gradient solver of the implicit step.

mod block_csr;
mod block_tridiagonal;
mod cg;
mod cholesky;
pub mod dense;
mod ic0;
mod ordering;
mod tube_multigrid;

pub use block_csr::BlockCsr;
pub use block_tridiagonal::{BlockTridiagonal, NotPositiveDefinite};
pub use cg::{Cg, CgResult, CgSettings, Preconditioner};
pub use cholesky::SparseCholesky;
pub use ic0::Ic0;
pub use ordering::FillOrdering;
pub use tube_multigrid::{TubeGrid, TubeMultigrid};

use crate::{Real, Vec3};

/// `Σ a_i · b_i` over node vectors.
#[inline]
pub fn dot(a: &[Vec3], b: &[Vec3]) -> Real {
    a.iter().zip(b).map(|(x, y)| x.dot(y)).sum()
}

/// `y ← y + s x`.
#[inline]
pub fn axpy(s: Real, x: &[Vec3], y: &mut [Vec3]) {
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi += xi * s;
    }
}
