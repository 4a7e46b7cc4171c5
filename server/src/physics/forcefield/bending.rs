//! `HingeBending`: bending stiffness for thin shells on triangle meshes,
//! which a membrane model lacks (a pure membrane tube has none and sags
//! unrealistically). One term per interior edge (hinge) with the four
//! nodes `x0, x1` (the edge) and `x2, x3` (the opposite corners): the
//! quadratic bending model of Bergou, Wardetzky, Harmon, Zorin and
//! Grinspun (2006),
//!
//! ```text
//! W = ½ Σ_hinges c_e ‖ Σ_k w_k u_k ‖²,    c_e = D / (A_0 + A_1),
//! w = (cot β0 + cot β1, cot α0 + cot α1, −(cot α0 + cot β0), −(cot α1 + cot β1))
//! ```
//!
//! with `α`, `β` the rest triangles' interior angles at `x0` and `x1`,
//! `D = E t³ / (12 (1 − ν²))` the plate's bending rigidity and `u = x − X`.
//! The coefficient is calibrated so that a strip rolled onto a cylinder of
//! radius R stores the plate energy `½ D A / R²` (within 3 % on a 40 × 4
//! strip, either direction; see the tests): Bergou et al.'s `3 / (A_0 +
//! A_1)` normalises the hinge vector differently and measured 2.9× too
//! stiff against the plate here. The weights annihilate affine fields of a flat hinge, so rigid
//! translations cost nothing; the energy is quadratic with a constant
//! Hessian (`K_kl = c_e w_k w_l I`), like the linear tensor-mass model it
//! is paired with, and like it is linearised about the rest shape (a large
//! rigid rotation of a curved rest shape shows ghost forces).
//!
//! Where the rigidity varies over the wall (a thickness or modulus read
//! per element), a hinge takes its two triangles' area-weighted mean,
//! `D_e = (A_0 D_0 + A_1 D_1) / (A_0 + A_1)`, which keeps the energy per
//! unit area of each side.
//!
//! The hinge couples `x2` and `x3`, which share no mesh edge: the block
//! pattern must include [`HingeBending::extra_pairs`].

use super::ForceField;
use crate::mesh::topology::edge_use_counts;
use crate::physics::linalg::BlockCsr;
use crate::physics::per_element::PerElement;
use crate::{Mat3, Real, Vec3};
use std::collections::HashMap;

pub struct HingeBending {
    hinges: Vec<[usize; 4]>,
    weights: Vec<[Real; 4]>,
    coeff: Vec<Real>,
    rest: Vec<Vec3>,
    slots: Vec<[[usize; 4]; 4]>,
}

fn cot(a: Vec3, b: Vec3) -> Real {
    a.dot(&b) / a.cross(&b).norm()
}

impl HingeBending {
    /// The interior edges as hinges `[x0, x1, x2, x3]`, sorted.
    pub fn hinges(tris: &[[usize; 3]]) -> Vec<[usize; 4]> {
        let counts = edge_use_counts(tris);
        let mut opposite: HashMap<[usize; 2], Vec<usize>> = HashMap::new();
        for t in tris {
            for k in 0..3 {
                let (i, j, o) = (t[k], t[(k + 1) % 3], t[(k + 2) % 3]);
                let key = [i.min(j), i.max(j)];
                if counts[&key] == 2 {
                    opposite.entry(key).or_default().push(o);
                }
            }
        }
        let mut hinges: Vec<[usize; 4]> = opposite
            .into_iter()
            .filter(|(_, o)| o.len() == 2)
            .map(|([i, j], o)| [i, j, o[0], o[1]])
            .collect();
        hinges.sort_unstable();
        hinges
    }

    /// Node pairs the hinges couple beyond the mesh's edges.
    pub fn extra_pairs(tris: &[[usize; 3]]) -> Vec<[usize; 2]> {
        Self::hinges(tris)
            .into_iter()
            .map(|h| [h[2].min(h[3]), h[2].max(h[3])])
            .collect()
    }

    /// `rigidity` is D (N·m), one for all triangles or one per triangle;
    /// `pattern` must include [`Self::extra_pairs`].
    pub fn new(
        rest: &[Vec3],
        tris: &[[usize; 3]],
        rigidity: impl Into<PerElement<Real>>,
        pattern: &BlockCsr,
    ) -> Self {
        let rigidity = rigidity.into();
        let sorted = |mut t: [usize; 3]| {
            t.sort_unstable();
            t
        };
        let triangle: HashMap<[usize; 3], usize> = tris
            .iter()
            .enumerate()
            .map(|(e, &t)| (sorted(t), e))
            .collect();
        let hinges = Self::hinges(tris);
        let mut weights = Vec::with_capacity(hinges.len());
        let mut coeff = Vec::with_capacity(hinges.len());
        let mut slots = Vec::with_capacity(hinges.len());
        for h in &hinges {
            let [x0, x1, x2, x3] = h.map(|i| rest[i]);
            let (ca0, ca1) = (cot(x1 - x0, x2 - x0), cot(x1 - x0, x3 - x0));
            let (cb0, cb1) = (cot(x0 - x1, x2 - x1), cot(x0 - x1, x3 - x1));
            weights.push([cb0 + cb1, ca0 + ca1, -(ca0 + cb0), -(ca1 + cb1)]);
            let a0 = 0.5 * (x1 - x0).cross(&(x2 - x0)).norm();
            let a1 = 0.5 * (x1 - x0).cross(&(x3 - x0)).norm();
            let d0 = rigidity.at(triangle[&sorted([h[0], h[1], h[2]])]);
            let d1 = rigidity.at(triangle[&sorted([h[0], h[1], h[3]])]);
            coeff.push((a0 * d0 + a1 * d1) / ((a0 + a1) * (a0 + a1)));
            let mut s = [[0usize; 4]; 4];
            for a in 0..4 {
                for b in 0..4 {
                    s[a][b] = pattern
                        .slot(h[a], h[b])
                        .expect("the pattern includes HingeBending::extra_pairs");
                }
            }
            slots.push(s);
        }
        HingeBending {
            hinges,
            weights,
            coeff,
            rest: rest.to_vec(),
            slots,
        }
    }

    #[inline]
    fn hinge_vector(&self, e: usize, x: &[Vec3]) -> Vec3 {
        let h = self.hinges[e];
        let w = self.weights[e];
        (0..4).map(|k| (x[h[k]] - self.rest[h[k]]) * w[k]).sum()
    }
}

impl ForceField for HingeBending {
    fn name(&self) -> &'static str {
        "hinge-bending"
    }

    fn energy(&self, x: &[Vec3]) -> Real {
        (0..self.hinges.len())
            .map(|e| 0.5 * self.coeff[e] * self.hinge_vector(e, x).norm_squared())
            .sum()
    }

    fn add_force(&self, x: &[Vec3], f: &mut [Vec3]) {
        for e in 0..self.hinges.len() {
            let b = self.hinge_vector(e, x) * self.coeff[e];
            for k in 0..4 {
                f[self.hinges[e][k]] -= b * self.weights[e][k];
            }
        }
    }

    fn add_stiffness(&self, _x: &[Vec3], k: &mut BlockCsr, scale: Real) {
        for e in 0..self.hinges.len() {
            let w = self.weights[e];
            let c = self.coeff[e] * scale;
            for a in 0..4 {
                for b in 0..4 {
                    k.values[self.slots[e][a][b]] += Mat3::identity() * (c * w[a] * w[b]);
                }
            }
        }
    }

    fn is_linear(&self) -> bool {
        true
    }
}
