//! `StvkTet`: the non-linear tensor-mass model (Picinbono, Delingette,
//! Ayache) on tetrahedra, St Venant–Kirchhoff material. Green–Lagrange
//! strain `E = (FᵀF − I)/2` makes it rotation invariant; it softens under
//! strong compression and its tangent can become indefinite there.
//!
//! Picinbono's tensor form expands the energy into a degree-4 polynomial
//! of the displacements with coefficients on vertices, edges, triangles and
//! tetrahedra. That polynomial is exactly this element's energy; here it is
//! evaluated element by element (`S = λ tr(E) I + 2 μ E`, `P = F S`,
//! `f_i = −V P m_i`), which computes the same forces and tangent with less
//! storage on meshes of this size.
//!
//! Tangent block between corners i and j (with `a_k = F m_k`):
//! `K_ij = V [ (m_j · S m_i) I + λ a_i a_jᵀ + μ a_j a_iᵀ + μ (m_i · m_j) F Fᵀ ]`.

use super::{tet_slots, ForceField, TetShape};
use crate::physics::linalg::BlockCsr;
use crate::physics::material::Lame;
use crate::{Mat3, Real, Vec3};

pub struct StvkTet {
    tets: Vec<[usize; 4]>,
    shapes: Vec<TetShape>,
    slots: Vec<[[usize; 4]; 4]>,
    lame: Lame,
}

impl StvkTet {
    pub fn new(rest: &[Vec3], tets: &[[usize; 4]], lame: Lame, pattern: &BlockCsr) -> Self {
        StvkTet {
            tets: tets.to_vec(),
            shapes: tets
                .iter()
                .map(|t| TetShape::new(t.map(|i| rest[i])))
                .collect(),
            slots: tets.iter().map(|&t| tet_slots(pattern, t)).collect(),
            lame,
        }
    }

    /// Deformation gradient, Green strain and second Piola stress of `e`.
    #[inline]
    fn kinematics(&self, e: usize, x: &[Vec3]) -> (Mat3, Mat3, Mat3) {
        let f = self.shapes[e].gradient(self.tets[e].map(|i| x[i]));
        let green = (f.transpose() * f - Mat3::identity()) * 0.5;
        let s =
            Mat3::identity() * (self.lame.lambda * green.trace()) + green * (2.0 * self.lame.mu);
        (f, green, s)
    }
}

impl ForceField for StvkTet {
    fn name(&self) -> &'static str {
        "tensor-mass-stvk"
    }

    fn energy(&self, x: &[Vec3]) -> Real {
        let Lame { lambda, mu } = self.lame;
        (0..self.tets.len())
            .map(|e| {
                let (_, green, _) = self.kinematics(e, x);
                let tr = green.trace();
                self.shapes[e].volume * (0.5 * lambda * tr * tr + mu * green.norm_squared())
            })
            .sum()
    }

    fn add_force(&self, x: &[Vec3], f: &mut [Vec3]) {
        for (e, t) in self.tets.iter().enumerate() {
            let (fm, _, s) = self.kinematics(e, x);
            let p = fm * s * self.shapes[e].volume;
            for a in 0..4 {
                f[t[a]] -= p * self.shapes[e].grad[a];
            }
        }
    }

    fn add_stiffness(&self, x: &[Vec3], k: &mut BlockCsr, scale: Real) {
        let Lame { lambda, mu } = self.lame;
        for (e, slots) in self.slots.iter().enumerate() {
            let (fm, _, s) = self.kinematics(e, x);
            let shape = &self.shapes[e];
            let v = shape.volume * scale;
            let ff_t = fm * fm.transpose();
            let a_vec = shape.grad.map(|m| fm * m);
            let sm = shape.grad.map(|m| s * m);
            for i in 0..4 {
                for j in 0..4 {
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
