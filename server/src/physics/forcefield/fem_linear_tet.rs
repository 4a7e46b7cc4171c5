//! `FemLinearTet`: linear-elastic FEM on linear tetrahedra, written the
//! straightforward per-element way. It is the reference the tensor-mass
//! model is tested against, and a model a scene may pick (`fem-linear`).

use super::{tet_slots, ForceField, TetShape};
use crate::physics::linalg::BlockCsr;
use crate::physics::material::Lame;
use crate::{Mat3, Real, Vec3};

pub struct FemLinearTet {
    rest: Vec<Vec3>,
    tets: Vec<[usize; 4]>,
    shapes: Vec<TetShape>,
    slots: Vec<[[usize; 4]; 4]>,
    lame: Lame,
}

impl FemLinearTet {
    pub fn new(rest: &[Vec3], tets: &[[usize; 4]], lame: Lame, pattern: &BlockCsr) -> Self {
        let shapes = tets
            .iter()
            .map(|t| TetShape::new(t.map(|i| rest[i])))
            .collect();
        FemLinearTet {
            rest: rest.to_vec(),
            tets: tets.to_vec(),
            shapes,
            slots: tets.iter().map(|&t| tet_slots(pattern, t)).collect(),
            lame,
        }
    }

    /// Small strain of element `e` at positions `x`.
    fn strain(&self, e: usize, x: &[Vec3]) -> Mat3 {
        let t = self.tets[e];
        let g = self.shapes[e].gradient(t.map(|i| x[i] - self.rest[i]));
        (g + g.transpose()) * 0.5
    }

    /// The element stiffness block between local corners `a` and `b`:
    /// `V (λ m_a m_bᵀ + μ m_b m_aᵀ + μ (m_a · m_b) I)`.
    pub fn element_block(shape: &TetShape, lame: Lame, a: usize, b: usize) -> Mat3 {
        let (ma, mb) = (shape.grad[a], shape.grad[b]);
        (ma * mb.transpose() * lame.lambda
            + mb * ma.transpose() * lame.mu
            + Mat3::identity() * (lame.mu * ma.dot(&mb)))
            * shape.volume
    }
}

impl ForceField for FemLinearTet {
    fn name(&self) -> &'static str {
        "fem-linear"
    }

    fn energy(&self, x: &[Vec3]) -> Real {
        let Lame { lambda, mu } = self.lame;
        (0..self.tets.len())
            .map(|e| {
                let eps = self.strain(e, x);
                let tr = eps.trace();
                self.shapes[e].volume * (0.5 * lambda * tr * tr + mu * eps.norm_squared())
            })
            .sum()
    }

    fn add_force(&self, x: &[Vec3], f: &mut [Vec3]) {
        let Lame { lambda, mu } = self.lame;
        for (e, t) in self.tets.iter().enumerate() {
            let eps = self.strain(e, x);
            let sigma = Mat3::identity() * (lambda * eps.trace()) + eps * (2.0 * mu);
            let s = &self.shapes[e];
            for a in 0..4 {
                f[t[a]] -= sigma * s.grad[a] * s.volume;
            }
        }
    }

    fn add_stiffness(&self, _x: &[Vec3], k: &mut BlockCsr, scale: Real) {
        for (e, slots) in self.slots.iter().enumerate() {
            let s = &self.shapes[e];
            for a in 0..4 {
                for b in 0..4 {
                    k.values[slots[a][b]] += Self::element_block(s, self.lame, a, b) * scale;
                }
            }
        }
    }

    fn is_linear(&self) -> bool {
        true
    }
}
