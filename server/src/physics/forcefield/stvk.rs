//! `Stvk`: the non-linear tensor-mass model (Picinbono, Delingette,
//! Ayache), St Venant–Kirchhoff material, on tetrahedra (`StvkTet`) and
//! membrane triangles (`StvkTri`, plane stress). Green–Lagrange strain
//! `E = (FᵀF − P)/2` makes it rotation invariant; it softens under strong
//! compression and its tangent can become indefinite there.
//!
//! Picinbono's tensor form expands the energy into a degree-4 polynomial
//! of the displacements with coefficients on vertices, edges, triangles and
//! tetrahedra. That polynomial is exactly this element's energy; here it is
//! evaluated element by element (`S = λ tr(E) P + 2 μ E`, `Π = F S`,
//! `f_i = −m Π m_i`), which computes the same forces and tangent with less
//! storage on meshes of this size.
//!
//! Tangent block between corners i and j (with `a_k = F m_k`):
//! `K_ij = m [ (m_j · S m_i) I + λ a_i a_jᵀ + μ a_j a_iᵀ + μ (m_i · m_j) F Fᵀ ]`.

use super::{simplex_slots, ForceField, SimplexShape};
use crate::physics::linalg::BlockCsr;
use crate::physics::material::Lame;
use crate::physics::per_element::PerElement;
use crate::{Mat3, Real, Vec3};

pub struct Stvk<const N: usize> {
    elements: Vec<[usize; N]>,
    shapes: Vec<SimplexShape<N>>,
    slots: Vec<[[usize; N]; N]>,
    lame: PerElement<Lame>,
}

pub type StvkTet = Stvk<4>;
pub type StvkTri = Stvk<3>;

impl Stvk<4> {
    pub fn new(
        rest: &[Vec3],
        tets: &[[usize; 4]],
        lame: impl Into<PerElement<Lame>>,
        pattern: &BlockCsr,
    ) -> Self {
        let shapes = SimplexShape::<4>::of_tets(rest, tets);
        Self::from_shapes(tets, shapes, lame, pattern)
    }
}

impl Stvk<3> {
    /// `lame` must be the plane-stress pair.
    pub fn new(
        rest: &[Vec3],
        tris: &[[usize; 3]],
        thickness: impl Into<PerElement<Real>>,
        lame: impl Into<PerElement<Lame>>,
        pattern: &BlockCsr,
    ) -> Self {
        let shapes = SimplexShape::<3>::of_tris(rest, tris, thickness);
        Self::from_shapes(tris, shapes, lame, pattern)
    }
}

impl<const N: usize> Stvk<N> {
    fn from_shapes(
        elements: &[[usize; N]],
        shapes: Vec<SimplexShape<N>>,
        lame: impl Into<PerElement<Lame>>,
        pattern: &BlockCsr,
    ) -> Self {
        Stvk {
            elements: elements.to_vec(),
            shapes,
            slots: elements
                .iter()
                .map(|&t| simplex_slots(pattern, t))
                .collect(),
            lame: lame.into(),
        }
    }

    /// Deformation gradient, Green strain and second Piola stress of `e`.
    #[inline]
    fn kinematics(&self, e: usize, x: &[Vec3]) -> (Mat3, Mat3, Mat3) {
        let shape = &self.shapes[e];
        let f = shape.gradient(self.elements[e].map(|i| x[i]));
        let green = (f.transpose() * f - shape.proj) * 0.5;
        let Lame { lambda, mu } = self.lame.at(e);
        let s = shape.proj * (lambda * green.trace()) + green * (2.0 * mu);
        (f, green, s)
    }
}

impl<const N: usize> ForceField for Stvk<N> {
    fn name(&self) -> &'static str {
        "tensor-mass-stvk"
    }

    fn energy(&self, x: &[Vec3]) -> Real {
        (0..self.elements.len())
            .map(|e| {
                self.shapes[e].measure * self.lame.at(e).energy_density(&self.kinematics(e, x).1)
            })
            .sum()
    }

    fn add_force(&self, x: &[Vec3], f: &mut [Vec3]) {
        for (e, t) in self.elements.iter().enumerate() {
            let (fm, _, s) = self.kinematics(e, x);
            let p = fm * s * self.shapes[e].measure;
            for a in 0..N {
                f[t[a]] -= p * self.shapes[e].grad[a];
            }
        }
    }

    fn add_stiffness(&self, x: &[Vec3], k: &mut BlockCsr, scale: Real) {
        for (e, slots) in self.slots.iter().enumerate() {
            let Lame { lambda, mu } = self.lame.at(e);
            let (fm, _, s) = self.kinematics(e, x);
            let shape = &self.shapes[e];
            let v = shape.measure * scale;
            let ff_t = fm * fm.transpose();
            let a_vec = shape.grad.map(|m| fm * m);
            let sm = shape.grad.map(|m| s * m);
            for i in 0..N {
                for j in 0..N {
                    let mi = shape.grad[i];
                    let mj = shape.grad[j];
                    let blk = Mat3::identity() * (mj.dot(&sm[i]))
                        + a_vec[i] * a_vec[j].transpose() * lambda
                        + a_vec[j] * a_vec[i].transpose() * mu
                        + ff_t * (mu * mi.dot(&mj));
                    k.values[slots[i][j]] += blk * v;
                }
            }
        }
    }

    fn is_linear(&self) -> bool {
        false
    }
}
