//! `FemCorotational`: corotational linear FEM on tetrahedra
//! (`FemCorotationalTet`) and membrane triangles (`FemCorotationalTri`).
//! Each element's rotation `R` is the polar factor of its deformation
//! gradient; the element is linear in the rotated frame,
//! `f = −R K (Rᵀ x − X)`, hence rotation invariant where linear FEM has
//! ghost forces.
//!
//! With `S = Rᵀ F` this is the first Piola stress
//! `Π = 2 μ (F − R) + λ tr(S − I) R` of the energy
//! `W = m [ μ ‖F − R‖² + λ/2 tr(S − I)² ]`, and `f_i = −m Π m_i`.
//! The exact tangent differentiates `R` too: `dR = R [w]×` with
//! `w = (tr(S) I − S)⁻¹ vee(Rᵀ dF − dFᵀ R)`, so
//! `dΠ = 2 μ (dF − dR) + λ tr(Rᵀ dF) R + λ tr(S − I) dR`.
//!
//! Triangles use `F̂ = F + n n₀ᵀ` (current unit normal `n`, rest normal
//! `n₀`): its polar factor maps `n₀` to `n`, so the 3D energy of `F̂` is
//! the membrane's corotational energy with the plane-stress `λ*`. The
//! normal's own variation does no work (`Π n₀ ∥ n ⊥ dn`) and drops out of
//! the forces, but not out of the tangent, which carries `dn n₀ᵀ` in `dF̂`.
//!
//! `frozen = true` uses the rest stiffness `K` instead of the tangent
//! (constant, so the implicit matrix is factored once): cheaper steps, an
//! approximate Newton direction under large rotations.
//!
//! A viscoelastic wall ([`FemCorotational::with_prony`]) keeps each Prony
//! term's stress `q_k` in each element's rotated frame, updated from the
//! rotation-free strain `E = sym(S) − I` as [`super::Viscoelastic`] does
//! (exact for strain linear within a step). Within a step the stress is
//! `s σ̂(E(x)) + ĉ`, `ĉ = Σ_k (a_k q_k − γ_k σ̂(E^n))`: the first part is the
//! elastic model scaled, the second is applied through the rotation of the
//! step's start, `R^n ĉ`, a constant Piola stress. Rotating the memory with
//! `R(x)` instead would make it a force with no potential and a
//! non-symmetric tangent; lagging its rotation one step keeps the step's
//! system symmetric positive definite, at an error of the rotation in one
//! step times the memory's stress.

use std::cell::Cell;

use super::polar::rotation;
use super::rotated_memory::RotatedMemory;
use super::{simplex_slots, FemLinear, ForceField, PronyTerm, SimplexShape};
use crate::physics::linalg::BlockCsr;
use crate::physics::material::Lame;
use crate::physics::per_element::PerElement;
use crate::{Mat3, Real, Vec3};

pub struct FemCorotational<const N: usize> {
    elements: Vec<[usize; N]>,
    shapes: Vec<SimplexShape<N>>,
    /// Rest unit normals (triangles only).
    rest_normals: Vec<Vec3>,
    slots: Vec<[[usize; N]; N]>,
    lame: PerElement<Lame>,
    frozen: bool,
    memory: Option<RotatedMemory>,
    /// The first element whose tangent had no inverse this step.
    inverted: Cell<Option<usize>>,
}

pub type FemCorotationalTet = FemCorotational<4>;
pub type FemCorotationalTri = FemCorotational<3>;

impl FemCorotational<4> {
    pub fn new(
        rest: &[Vec3],
        tets: &[[usize; 4]],
        lame: impl Into<PerElement<Lame>>,
        pattern: &BlockCsr,
        frozen: bool,
    ) -> Self {
        FemCorotational {
            elements: tets.to_vec(),
            shapes: SimplexShape::<4>::of_tets(rest, tets),
            rest_normals: Vec::new(),
            slots: tets.iter().map(|&t| simplex_slots(pattern, t)).collect(),
            lame: lame.into(),
            frozen,
            memory: None,
            inverted: Cell::new(None),
        }
    }
}

impl FemCorotational<3> {
    /// `lame` must be the plane-stress pair.
    pub fn new(
        rest: &[Vec3],
        tris: &[[usize; 3]],
        thickness: impl Into<PerElement<Real>>,
        lame: impl Into<PerElement<Lame>>,
        pattern: &BlockCsr,
        frozen: bool,
    ) -> Self {
        FemCorotational {
            elements: tris.to_vec(),
            shapes: SimplexShape::<3>::of_tris(rest, tris, thickness),
            rest_normals: tris
                .iter()
                .map(|t| unit_normal(t.map(|i| rest[i])).0)
                .collect(),
            slots: tris.iter().map(|&t| simplex_slots(pattern, t)).collect(),
            lame: lame.into(),
            frozen,
            memory: None,
            inverted: Cell::new(None),
        }
    }
}

/// Unit normal of a triangle and the length of `(b − a) × (c − a)`.
fn unit_normal<const N: usize>(p: [Vec3; N]) -> (Vec3, Real) {
    let nn = (p[1] - p[0]).cross(&(p[2] - p[0]));
    let len = nn.norm();
    (if len > 0.0 { nn / len } else { Vec3::zeros() }, len)
}

fn skew(w: Vec3) -> Mat3 {
    Mat3::new(0.0, -w.z, w.y, w.z, 0.0, -w.x, -w.y, w.x, 0.0)
}

impl<const N: usize> FemCorotational<N> {
    /// The viscoelastic wall of this model: the Prony series `terms` on
    /// its (instantaneous) moduli, `h` the first step's size.
    pub fn with_prony(mut self, terms: &[PronyTerm], h: Real) -> Self {
        self.memory = Some(RotatedMemory::new(terms, self.elements.len(), h));
        self
    }

    /// `F̂`, `R`, `S` of element `e`, and (triangles) the current unit
    /// normal and the length of the unnormalised one.
    #[inline]
    fn kinematics(&self, e: usize, x: &[Vec3]) -> (Mat3, Mat3, Mat3, Vec3, Real) {
        let p = self.elements[e].map(|i| x[i]);
        let mut f = self.shapes[e].gradient(p);
        let (mut n, mut len) = (Vec3::zeros(), 0.0);
        if N == 3 {
            (n, len) = unit_normal(p);
            f += n * self.rest_normals[e].transpose();
        }
        let r = rotation(&f);
        let s = r.transpose() * f;
        (f, r, s, n, len)
    }
}

impl<const N: usize> ForceField for FemCorotational<N> {
    fn name(&self) -> &'static str {
        "fem-corotational"
    }

    /// With a memory: the step's pseudo-energy `s W(x) + Σ_e m_e (R^n ĉ)_e : F_e(x)`,
    /// whose gradient the constant Piola stress is.
    fn energy(&self, x: &[Vec3]) -> Real {
        let elastic: Real = (0..self.elements.len())
            .map(|e| {
                let Lame { lambda, mu } = self.lame.at(e);
                let (f, r, s, _, _) = self.kinematics(e, x);
                let tr = s.trace() - 3.0;
                self.shapes[e].measure * (mu * (f - r).norm_squared() + 0.5 * lambda * tr * tr)
            })
            .sum();
        let Some(m) = &self.memory else {
            return elastic;
        };
        let work: Real = (0..self.elements.len())
            .map(|e| {
                let shape = &self.shapes[e];
                let f = shape.gradient(self.elements[e].map(|i| x[i]));
                shape.measure * m.constant[e].component_mul(&f).sum()
            })
            .sum();
        m.scale * elastic + work
    }

    fn add_force(&self, x: &[Vec3], f: &mut [Vec3]) {
        for (e, t) in self.elements.iter().enumerate() {
            let Lame { lambda, mu } = self.lame.at(e);
            let (fm, r, s, _, _) = self.kinematics(e, x);
            let mut p = (fm - r) * (2.0 * mu) + r * (lambda * (s.trace() - 3.0));
            if let Some(m) = &self.memory {
                p = p * m.scale + m.constant[e];
            }
            let p = p * self.shapes[e].measure;
            for a in 0..N {
                f[t[a]] -= p * self.shapes[e].grad[a];
            }
        }
    }

    fn add_stiffness(&self, x: &[Vec3], k: &mut BlockCsr, scale: Real) {
        // The memory's constant stress has no tangent; the elastic part is
        // scaled by the step's `s`.
        let scale = scale * self.memory.as_ref().map_or(1.0, |m| m.scale);
        for (e, slots) in self.slots.iter().enumerate() {
            let shape = &self.shapes[e];
            let Lame { lambda, mu } = self.lame.at(e);
            if self.frozen {
                for a in 0..N {
                    for b in 0..N {
                        k.values[slots[a][b]] +=
                            FemLinear::<N>::element_block(shape, self.lame.at(e), a, b) * scale;
                    }
                }
                continue;
            }
            let (_, r, s, n, len) = self.kinematics(e, x);
            let tr_s = s.trace();
            let Some(inv) = (Mat3::identity() * tr_s - s).try_inverse() else {
                // Inverted or flat: no tangent, and the step is refused
                // naming the element.
                self.inverted.set(self.inverted.get().or(Some(e)));
                continue;
            };
            let v = shape.measure * scale;
            // Triangles: the normal's derivative, dn = (I − n nᵀ) dN / |N|,
            // with dN = δ × (e1 − e2), δ × e2, e1 × δ for corners 0, 1, 2.
            let (e1, e2) = if N == 3 {
                let p = self.elements[e].map(|i| x[i]);
                (p[1] - p[0], p[2] - p[0])
            } else {
                (Vec3::zeros(), Vec3::zeros())
            };
            let proj_n = Mat3::identity() - n * n.transpose();
            for j in 0..N {
                let mj = shape.grad[j];
                for c in 0..3 {
                    let mut delta = Vec3::zeros();
                    delta[c] = 1.0;
                    let mut df = delta * mj.transpose();
                    if N == 3 && len > 0.0 {
                        let dn_raw = match j {
                            0 => delta.cross(&(e1 - e2)),
                            1 => delta.cross(&e2),
                            _ => e1.cross(&delta),
                        };
                        df += (proj_n * dn_raw / len) * self.rest_normals[e].transpose();
                    }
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
                    for i in 0..N {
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

    fn begin_step(&mut self, h: Real) {
        self.inverted.set(None);
        if let Some(m) = &mut self.memory {
            m.set_step(h);
        }
    }

    fn inverted_element(&self) -> Option<usize> {
        self.inverted.get()
    }

    fn commit(&mut self, x: &[Vec3]) {
        let Some(mut m) = self.memory.take() else {
            return;
        };
        for e in 0..self.elements.len() {
            let (_, r, s, _, _) = self.kinematics(e, x);
            m.advance(e, self.lame.at(e), &s, &r);
        }
        m.update_constants();
        self.memory = Some(m);
    }

    fn reset_memory(&mut self) {
        if let Some(m) = &mut self.memory {
            m.reset();
        }
    }
}
