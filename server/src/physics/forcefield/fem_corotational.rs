//! `FemCorotationalTet`: corotational linear FEM on tetrahedra. Each
//! element's rotation `R` is the polar factor of its deformation gradient
//! `F`; the element is linear in the rotated frame,
//! `f = −R K (Rᵀ x − X)`, hence rotation invariant where linear FEM has
//! ghost forces.
//!
//! With `S = Rᵀ F` this is the first Piola stress
//! `Π = 2 μ (F − R) + λ tr(S − I) R` of the energy
//! `W = V [ μ ‖F − R‖² + λ/2 tr(S − I)² ]`, and `f_i = −V Π m_i`.
//! The exact tangent differentiates `R` too: `dR = R [w]×` with
//! `w = (tr(S) I − S)⁻¹ vee(Rᵀ dF − dFᵀ R)`, so
//! `dΠ = 2 μ (dF − dR) + λ tr(Rᵀ dF) R + λ tr(S − I) dR`.
//! `frozen = true` uses the rest stiffness `K` instead (constant, so the
//! implicit matrix is factored once): cheaper steps, an approximate
//! Newton direction under large rotations.

use super::polar::rotation;
use super::{simplex_slots, FemLinear, ForceField, SimplexShape};
use crate::physics::linalg::BlockCsr;
use crate::physics::material::Lame;
use crate::{Mat3, Real, Vec3};

pub struct FemCorotationalTet {
    tets: Vec<[usize; 4]>,
    shapes: Vec<SimplexShape<4>>,
    slots: Vec<[[usize; 4]; 4]>,
    lame: Lame,
    frozen: bool,
}

impl FemCorotationalTet {
    pub fn new(
        rest: &[Vec3],
        tets: &[[usize; 4]],
        lame: Lame,
        pattern: &BlockCsr,
        frozen: bool,
    ) -> Self {
        FemCorotationalTet {
            tets: tets.to_vec(),
            shapes: tets
                .iter()
                .map(|t| SimplexShape::<4>::new(t.map(|i| rest[i])))
                .collect(),
            slots: tets.iter().map(|&t| simplex_slots(pattern, t)).collect(),
            lame,
            frozen,
        }
    }

    #[inline]
    fn kinematics(&self, e: usize, x: &[Vec3]) -> (Mat3, Mat3, Mat3) {
        let f = self.shapes[e].gradient(self.tets[e].map(|i| x[i]));
        let r = rotation(&f);
        let s = r.transpose() * f;
        (f, r, s)
    }
}

fn skew(w: Vec3) -> Mat3 {
    Mat3::new(0.0, -w.z, w.y, w.z, 0.0, -w.x, -w.y, w.x, 0.0)
}

impl ForceField for FemCorotationalTet {
    fn name(&self) -> &'static str {
        "fem-corotational"
    }

    fn energy(&self, x: &[Vec3]) -> Real {
        let Lame { lambda, mu } = self.lame;
        (0..self.tets.len())
            .map(|e| {
                let (f, r, s) = self.kinematics(e, x);
                let tr = s.trace() - 3.0;
                self.shapes[e].measure * (mu * (f - r).norm_squared() + 0.5 * lambda * tr * tr)
            })
            .sum()
    }

    fn add_force(&self, x: &[Vec3], f: &mut [Vec3]) {
        let Lame { lambda, mu } = self.lame;
        for (e, t) in self.tets.iter().enumerate() {
            let (fm, r, s) = self.kinematics(e, x);
            let p =
                ((fm - r) * (2.0 * mu) + r * (lambda * (s.trace() - 3.0))) * self.shapes[e].measure;
            for a in 0..4 {
                f[t[a]] -= p * self.shapes[e].grad[a];
            }
        }
    }

    fn add_stiffness(&self, x: &[Vec3], k: &mut BlockCsr, scale: Real) {
        let Lame { lambda, mu } = self.lame;
        for (e, slots) in self.slots.iter().enumerate() {
            let shape = &self.shapes[e];
            if self.frozen {
                for a in 0..4 {
                    for b in 0..4 {
                        k.values[slots[a][b]] +=
                            FemLinear::<4>::element_block(shape, self.lame, a, b) * scale;
                    }
                }
                continue;
            }
            let (_, r, s) = self.kinematics(e, x);
            let tr_s = s.trace();
            let inv = (Mat3::identity() * tr_s - s)
                .try_inverse()
                .unwrap_or_else(Mat3::zeros);
            let v = shape.measure * scale;
            for j in 0..4 {
                let mj = shape.grad[j];
                for c in 0..3 {
                    // dF = e_c m_jᵀ.
                    let mut ec = Vec3::zeros();
                    ec[c] = 1.0;
                    let df = ec * mj.transpose();
                    let g = r.transpose() * df;
                    let w = inv
                        * Vec3::new(
                            g[(2, 1)] - g[(1, 2)],
                            g[(0, 2)] - g[(2, 0)],
                            g[(1, 0)] - g[(0, 1)],
                        );
                    let dr = r * skew(w);
                    let dp = (df - dr) * (2.0 * mu)
                        + r * (lambda * g.trace())
                        + dr * (lambda * (tr_s - 3.0));
                    for i in 0..4 {
                        let col = dp * shape.grad[i] * v;
                        let blk = &mut k.values[slots[i][j]];
                        for row in 0..3 {
                            blk[(row, c)] += col[row];
                        }
                    }
                }
            }
        }
    }

    fn is_linear(&self) -> bool {
        self.frozen
    }
}
