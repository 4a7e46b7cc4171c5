//! Force fields: one file per model. A force field knows its rest shape and
//! material; given current positions it gives its elastic energy (for
//! tests), adds its forces, and adds its stiffness `K = −∂f/∂x` into the
//! block-sparse pattern of the mesh's edge graph. The solver never knows
//! which model it runs.

mod fem_linear_tet;
mod stvk_tet;
mod tensor_mass_tet;
mod tet_shape;

pub use fem_linear_tet::FemLinearTet;
pub use stvk_tet::StvkTet;
pub use tensor_mass_tet::TensorMassTet;
pub use tet_shape::TetShape;

use super::linalg::BlockCsr;
use crate::{Real, Vec3};

/// An elastic force field over the mesh's nodes.
pub trait ForceField: Send {
    /// The model's scene name (`tensor-mass`, `fem-linear`, …).
    fn name(&self) -> &'static str;

    /// Elastic energy (J) at positions `x`.
    fn energy(&self, x: &[Vec3]) -> Real;

    /// `f ← f + f_elastic(x)`.
    fn add_force(&self, x: &[Vec3], f: &mut [Vec3]);

    /// `k ← k + scale · K(x)` with `K = −∂f/∂x`, into `k`'s pattern (the
    /// pattern the field was built against).
    fn add_stiffness(&self, x: &[Vec3], k: &mut BlockCsr, scale: Real);

    /// True when `K` does not depend on `x` (the implicit step may then
    /// keep its system matrix from one step to the next).
    fn is_linear(&self) -> bool;
}

/// Block slots of one tetrahedron's 4×4 node pairs in a [`BlockCsr`],
/// looked up once at build time so that assembly is a scatter.
pub(crate) fn tet_slots(pattern: &BlockCsr, t: [usize; 4]) -> [[usize; 4]; 4] {
    let mut s = [[0usize; 4]; 4];
    for a in 0..4 {
        for b in 0..4 {
            s[a][b] = pattern
                .slot(t[a], t[b])
                .expect("the pattern holds every edge of every tetrahedron");
        }
    }
    s
}
