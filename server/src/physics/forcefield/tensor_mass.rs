//! `TensorMass`: the linear tensor-mass model (Cotin, Delingette, Ayache)
//! on tetrahedra (`TensorMassTet`) and membrane triangles
//! (`TensorMassTri`). The element stiffness blocks are summed once, at
//! build time, into vertex tensors `K_ii` and edge tensors `K_ij` stored on
//! the edge graph; the elastic force is then a walk over vertices and
//! edges,
//!
//! ```text
//! f_i = −( K_ii u_i + Σ_{j ∈ N(i)} K_ij u_j )
//! ```
//!
//! which costs what a spring network costs. Both `K_ij` and `K_ji = K_ijᵀ`
//! are stored so that the walk reads memory in order. The walk uses the
//! displacement `u = x − X`, not `K X − K x`: the latter cancels two large
//! numbers and loses `|x| / |u|` of the forces' precision (1e-7 relative for
//! a 0.4 mm deflection of a 10 cm beam). Linear strain is not rotation
//! invariant: a rigidly rotated mesh feels ghost forces (see the tests).
//!
//! Triangles: the membrane's edge tensor is
//! `A t (λ* m_i m_jᵀ + μ m_j m_iᵀ + μ (m_i · m_j) P)` with the in-plane
//! projector `P`. SOFA's `TriangularTensorMassForceField` builds its edge
//! tensors with the 3×3 identity where `P` belongs, which adds a spurious
//! out-of-plane stiffness along `n nᵀ` (here `μ (m_i · m_j) n nᵀ` per
//! element). [`TensorMassTri::with_identity_projector`] builds that
//! variant for the comparison in the tests and BENCHMARKS.md, never for
//! scenes.

use super::{FemLinear, ForceField, SimplexShape};
use crate::physics::linalg::BlockCsr;
use crate::physics::material::Lame;
use crate::physics::per_element::PerElement;
use crate::{Mat3, Real, Vec3};

pub struct TensorMass<const N: usize> {
    /// Vertex and edge tensors, on the mesh's edge-graph pattern.
    tensors: BlockCsr,
    rest: Vec<Vec3>,
}

pub type TensorMassTet = TensorMass<4>;
pub type TensorMassTri = TensorMass<3>;

impl<const N: usize> TensorMass<N> {
    fn from_shapes(
        rest: &[Vec3],
        elements: &[[usize; N]],
        shapes: &[SimplexShape<N>],
        lame: impl Into<PerElement<Lame>>,
        pattern: &BlockCsr,
    ) -> Self {
        let lame = lame.into();
        let mut tensors = pattern.clone();
        tensors.set_zero();
        for (e, (t, shape)) in elements.iter().zip(shapes).enumerate() {
            let lame = lame.at(e);
            for a in 0..N {
                for b in 0..N {
                    let slot = tensors
                        .slot(t[a], t[b])
                        .expect("the pattern holds every edge of every element");
                    tensors.values[slot] += FemLinear::<N>::element_block(shape, lame, a, b);
                }
            }
        }
        TensorMass {
            tensors,
            rest: rest.to_vec(),
        }
    }

    /// The stored tensors (vertex tensors on the diagonal, edge tensors off it).
    pub fn tensors(&self) -> &BlockCsr {
        &self.tensors
    }
}

impl TensorMass<4> {
    pub fn new(
        rest: &[Vec3],
        tets: &[[usize; 4]],
        lame: impl Into<PerElement<Lame>>,
        pattern: &BlockCsr,
    ) -> Self {
        let shapes: Vec<_> = SimplexShape::<4>::of_tets(rest, tets);
        Self::from_shapes(rest, tets, &shapes, lame, pattern)
    }
}

impl TensorMass<3> {
    /// `lame` must be the plane-stress pair.
    pub fn new(
        rest: &[Vec3],
        tris: &[[usize; 3]],
        thickness: impl Into<PerElement<Real>>,
        lame: impl Into<PerElement<Lame>>,
        pattern: &BlockCsr,
    ) -> Self {
        let shapes: Vec<_> = SimplexShape::<3>::of_tris(rest, tris, thickness);
        Self::from_shapes(rest, tris, &shapes, lame, pattern)
    }

    /// SOFA's variant: the identity where the in-plane projector belongs.
    /// For measuring the difference only.
    pub fn with_identity_projector(
        rest: &[Vec3],
        tris: &[[usize; 3]],
        thickness: Real,
        lame: Lame,
        pattern: &BlockCsr,
    ) -> Self {
        let shapes: Vec<_> = tris
            .iter()
            .map(|t| SimplexShape {
                proj: Mat3::identity(),
                ..SimplexShape::<3>::new(t.map(|i| rest[i]), thickness)
            })
            .collect();
        Self::from_shapes(rest, tris, &shapes, lame, pattern)
    }
}

impl<const N: usize> ForceField for TensorMass<N> {
    fn name(&self) -> &'static str {
        "tensor-mass"
    }

    fn energy(&self, x: &[Vec3]) -> Real {
        // ½ uᵀ K u, row by row.
        let k = &self.tensors;
        let mut e = 0.0;
        for i in 0..k.n() {
            let ui = x[i] - self.rest[i];
            let mut ku = Vec3::zeros();
            for s in k.row(i) {
                let j = k.col(s);
                ku += k.values[s] * (x[j] - self.rest[j]);
            }
            e += ui.dot(&ku);
        }
        0.5 * e
    }

    fn add_force(&self, x: &[Vec3], f: &mut [Vec3]) {
        let k = &self.tensors;
        for (i, fi) in f.iter_mut().enumerate() {
            let mut ku = Vec3::zeros();
            for s in k.row(i) {
                let j = k.col(s);
                ku += k.values[s] * (x[j] - self.rest[j]);
            }
            *fi -= ku;
        }
    }

    fn add_stiffness(&self, _x: &[Vec3], k: &mut BlockCsr, scale: Real) {
        for (kv, tv) in k.values.iter_mut().zip(&self.tensors.values) {
            *kv += tv * scale;
        }
    }

    fn is_linear(&self) -> bool {
        true
    }
}
