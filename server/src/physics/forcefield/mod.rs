//! Force fields: one file per model. A force field knows its rest shape and
//! material; given current positions it gives its elastic energy (for
//! tests), adds its forces, and adds its stiffness `K = −∂f/∂x` into the
//! block-sparse pattern of the mesh's edge graph. The solver never knows
//! which model it runs.

mod bending;
mod fem_corotational;
mod fem_linear;
mod mass_spring;
mod polar;
mod rotated_memory;
mod simplex;
mod stvk;
mod tensor_mass;
pub mod tet10;
mod viscoelastic;

pub use bending::HingeBending;
pub use fem_corotational::{FemCorotational, FemCorotationalTet, FemCorotationalTri};
pub use fem_linear::{FemLinear, FemLinearTet, FemLinearTri};
pub use mass_spring::MassSpring;
pub use polar::rotation;
pub use simplex::{SimplexShape, TetShape, TriShape};
pub use stvk::{Stvk, StvkTet, StvkTri};
pub use tensor_mass::{TensorMass, TensorMassTet, TensorMassTri};
pub use viscoelastic::{relaxation, PronyTerm, Viscoelastic};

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

    /// Before a step of size `h`: a field with a memory (viscoelastic)
    /// sets the step's coefficients. Elastic fields have none.
    fn begin_step(&mut self, _h: Real) {}

    /// After an accepted step that ended at `x`: a field with a memory
    /// advances it. Never called for a rejected step.
    fn commit(&mut self, _x: &[Vec3]) {}

    /// Back to rest: a field with a memory forgets it.
    fn reset_memory(&mut self) {}

    /// The first element whose tangent could not be formed since the
    /// step began (a corotational element whose stretch `tr(S) I − S` has
    /// no inverse: inverted or flat at a point), so that the step is
    /// refused naming it rather than assembled with a zero block. None for
    /// fields whose tangent always exists.
    fn inverted_element(&self) -> Option<usize> {
        None
    }
}

/// Block slots of one element's node pairs in a [`BlockCsr`], looked up
/// once at build time so that assembly is a scatter.
pub(crate) fn simplex_slots<const N: usize>(pattern: &BlockCsr, t: [usize; N]) -> [[usize; N]; N] {
    let mut s = [[0usize; N]; N];
    for a in 0..N {
        for b in 0..N {
            s[a][b] = pattern
                .slot(t[a], t[b])
                .expect("the pattern holds every edge of every element");
        }
    }
    s
}
