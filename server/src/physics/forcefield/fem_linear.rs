//! `FemLinear`: linear-elastic FEM on linear simplices, written the
//! straightforward per-element way: tetrahedra (`FemLinearTet`) and
//! plane-stress membrane triangles (`FemLinearTri`). It is the reference
//! the tensor-mass models are tested against, and a model a scene may pick
//! (`fem-linear`).

use super::{simplex_slots, ForceField, SimplexShape};
use crate::physics::linalg::BlockCsr;
use crate::physics::material::Lame;
use crate::physics::per_element::PerElement;
use crate::{Mat3, Real, Vec3};

pub struct FemLinear<const N: usize> {
    rest: Vec<Vec3>,
    elements: Vec<[usize; N]>,
    shapes: Vec<SimplexShape<N>>,
    slots: Vec<[[usize; N]; N]>,
    lame: PerElement<Lame>,
}

pub type FemLinearTet = FemLinear<4>;
pub type FemLinearTri = FemLinear<3>;

impl<const N: usize> FemLinear<N> {
    /// From rest positions, elements, their rest shapes (see
    /// [`SimplexShape`]), the Lamé coefficients (plane stress for
    /// triangles; one pair for all elements or one per element) and the
    /// block pattern.
    pub fn from_shapes(
        rest: &[Vec3],
        elements: &[[usize; N]],
        shapes: Vec<SimplexShape<N>>,
        lame: impl Into<PerElement<Lame>>,
        pattern: &BlockCsr,
    ) -> Self {
        FemLinear {
            rest: rest.to_vec(),
            elements: elements.to_vec(),
            shapes,
            slots: elements
                .iter()
                .map(|&t| simplex_slots(pattern, t))
                .collect(),
            lame: lame.into(),
        }
    }

    /// Small strain `ε = ½ (P G + Gᵀ P)` of element `e` at positions `x`.
    fn strain(&self, e: usize, x: &[Vec3]) -> Mat3 {
        let s = &self.shapes[e];
        let g = s.gradient(self.elements[e].map(|i| x[i] - self.rest[i]));
        (s.proj * g + g.transpose() * s.proj) * 0.5
    }

    /// The element stiffness block between local corners `a` and `b`:
    /// `m (λ m_a m_bᵀ + μ m_b m_aᵀ + μ (m_a · m_b) P)`.
    pub fn element_block(shape: &SimplexShape<N>, lame: Lame, a: usize, b: usize) -> Mat3 {
        let (ma, mb) = (shape.grad[a], shape.grad[b]);
        (ma * mb.transpose() * lame.lambda
            + mb * ma.transpose() * lame.mu
            + shape.proj * (lame.mu * ma.dot(&mb)))
            * shape.measure
    }
}

impl FemLinear<4> {
    pub fn new(
        rest: &[Vec3],
        tets: &[[usize; 4]],
        lame: impl Into<PerElement<Lame>>,
        pattern: &BlockCsr,
    ) -> Self {
        let shapes = SimplexShape::<4>::of_tets(rest, tets);
        Self::from_shapes(rest, tets, shapes, lame, pattern)
    }
}

impl FemLinear<3> {
    /// `lame` must be the plane-stress pair.
    pub fn new(
        rest: &[Vec3],
        tris: &[[usize; 3]],
        thickness: impl Into<PerElement<Real>>,
        lame: impl Into<PerElement<Lame>>,
        pattern: &BlockCsr,
    ) -> Self {
        let shapes = SimplexShape::<3>::of_tris(rest, tris, thickness);
        Self::from_shapes(rest, tris, shapes, lame, pattern)
    }
}

impl<const N: usize> ForceField for FemLinear<N> {
    fn name(&self) -> &'static str {
        "fem-linear"
    }

    fn energy(&self, x: &[Vec3]) -> Real {
        (0..self.elements.len())
            .map(|e| self.shapes[e].measure * self.lame.at(e).energy_density(&self.strain(e, x)))
            .sum()
    }

    fn add_force(&self, x: &[Vec3], f: &mut [Vec3]) {
        for (e, t) in self.elements.iter().enumerate() {
            let Lame { lambda, mu } = self.lame.at(e);
            let s = &self.shapes[e];
            let eps = self.strain(e, x);
            let sigma = s.proj * (lambda * eps.trace()) + eps * (2.0 * mu);
            for a in 0..N {
                f[t[a]] -= sigma * s.grad[a] * s.measure;
            }
        }
    }

    fn add_stiffness(&self, _x: &[Vec3], k: &mut BlockCsr, scale: Real) {
        for (e, slots) in self.slots.iter().enumerate() {
            let s = &self.shapes[e];
            let lame = self.lame.at(e);
            for a in 0..N {
                for b in 0..N {
                    k.values[slots[a][b]] += Self::element_block(s, lame, a, b) * scale;
                }
            }
        }
    }

    fn is_linear(&self) -> bool {
        true
    }
}
