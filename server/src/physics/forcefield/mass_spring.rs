//! `MassSpring`: a spring on every mesh edge,
//! `f_i = Σ_j k_ij (|x_j − x_i| − l_ij) (x_j − x_i) / |x_j − x_i|`.
//!
//! Spring constants from E by Van Gelder's rule as stated in physics.md:
//! `k = E Σ_e V_e / l²` over the tetrahedra sharing the edge, and
//! `k = E t Σ_e A_e / l²` over the triangles sharing it (membranes of
//! thickness t). The rule ignores ν; how far it lands from FEM is measured
//! in the tests and BENCHMARKS.md.
//!
//! Tangent per spring (`n` the unit direction, `d` the current length):
//! `B = k [ n nᵀ + (1 − l/d) (I − n nᵀ) ]`, added to `K_ii`, `K_jj` and
//! subtracted from `K_ij`, `K_ji`. Its geometric part `(1 − l/d)` is
//! negative in compression and would make `K` indefinite; it is clamped at
//! zero there (the positive part is kept), so the implicit system stays
//! positive definite. In tension the tangent is exact.

use super::ForceField;
use crate::physics::linalg::BlockCsr;
use crate::physics::per_element::PerElement;
use crate::{Mat3, Real, Vec3};
use std::collections::HashMap;

pub struct MassSpring {
    springs: Vec<[usize; 2]>,
    rest_length: Vec<Real>,
    stiffness: Vec<Real>,
    /// Slots of (i,i), (j,j), (i,j), (j,i).
    slots: Vec<[usize; 4]>,
}

impl MassSpring {
    /// Springs on the edges of `elements`, each element contributing
    /// `stiffness(e)` (its `E V` or `E t A`) to each of its edges' `k · l²`.
    fn from_elements<const N: usize>(
        rest: &[Vec3],
        elements: &[[usize; N]],
        stiffness: impl Fn(usize) -> Real,
        pattern: &BlockCsr,
    ) -> Self {
        let mut sum: HashMap<[usize; 2], Real> = HashMap::new();
        for (e, el) in elements.iter().enumerate() {
            let m = stiffness(e);
            for a in 0..N {
                for b in a + 1..N {
                    let key = [el[a].min(el[b]), el[a].max(el[b])];
                    *sum.entry(key).or_insert(0.0) += m;
                }
            }
        }
        let mut springs: Vec<[usize; 2]> = sum.keys().copied().collect();
        springs.sort_unstable();
        let rest_length: Vec<Real> = springs
            .iter()
            .map(|&[i, j]| (rest[j] - rest[i]).norm())
            .collect();
        let stiffness = springs
            .iter()
            .zip(&rest_length)
            .map(|(s, &l)| sum[s] / (l * l))
            .collect();
        let slots = springs
            .iter()
            .map(|&[i, j]| {
                let get = |a, b| pattern.slot(a, b).expect("the pattern holds every edge");
                [get(i, i), get(j, j), get(i, j), get(j, i)]
            })
            .collect();
        MassSpring {
            springs,
            rest_length,
            stiffness,
            slots,
        }
    }

    /// Springs on a tetrahedral mesh's edges: `k = Σ E V / l²`.
    pub fn tet(
        rest: &[Vec3],
        tets: &[[usize; 4]],
        young: impl Into<PerElement<Real>>,
        pattern: &BlockCsr,
    ) -> Self {
        let young = young.into();
        let ev = |e: usize| young.at(e) * crate::mesh::tet_mesh_volume(rest, tets[e]).abs();
        Self::from_elements(rest, tets, ev, pattern)
    }

    /// Springs on a membrane's edges: `k = Σ E t A / l²`.
    pub fn tri(
        rest: &[Vec3],
        tris: &[[usize; 3]],
        young: impl Into<PerElement<Real>>,
        thickness: impl Into<PerElement<Real>>,
        pattern: &BlockCsr,
    ) -> Self {
        let (young, thickness) = (young.into(), thickness.into());
        let eta = |e: usize| {
            let [a, b, c] = tris[e].map(|i| rest[i]);
            young.at(e) * 0.5 * (b - a).cross(&(c - a)).norm() * thickness.at(e)
        };
        Self::from_elements(rest, tris, eta, pattern)
    }

    /// Spring constants (N/m), in spring order (sorted edges).
    pub fn stiffnesses(&self) -> &[Real] {
        &self.stiffness
    }
}

impl ForceField for MassSpring {
    fn name(&self) -> &'static str {
        "mass-spring"
    }

    fn energy(&self, x: &[Vec3]) -> Real {
        self.springs
            .iter()
            .zip(self.rest_length.iter().zip(&self.stiffness))
            .map(|(&[i, j], (&l, &k))| {
                let s = (x[j] - x[i]).norm() - l;
                0.5 * k * s * s
            })
            .sum()
    }

    fn add_force(&self, x: &[Vec3], f: &mut [Vec3]) {
        for (s, &[i, j]) in self.springs.iter().enumerate() {
            let d = x[j] - x[i];
            let len = d.norm();
            if len == 0.0 {
                continue; // direction undefined; the pair is coincident
            }
            let fi = d * (self.stiffness[s] * (len - self.rest_length[s]) / len);
            f[i] += fi;
            f[j] -= fi;
        }
    }

    fn add_stiffness(&self, x: &[Vec3], k: &mut BlockCsr, scale: Real) {
        for (s, &[i, j]) in self.springs.iter().enumerate() {
            let d = x[j] - x[i];
            let len = d.norm();
            let ks = self.stiffness[s] * scale;
            let b = if len > 0.0 {
                let n = d / len;
                let nn = n * n.transpose();
                let geometric = (1.0 - self.rest_length[s] / len).max(0.0);
                (nn + (Mat3::identity() - nn) * geometric) * ks
            } else {
                Mat3::identity() * ks
            };
            let [ii, jj, ij, ji] = self.slots[s];
            k.values[ii] += b;
            k.values[jj] += b;
            k.values[ij] -= b;
            k.values[ji] -= b;
        }
    }

    fn is_linear(&self) -> bool {
        false
    }
}
