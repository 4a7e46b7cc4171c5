//! Quadratic (10-node) tetrahedra: the shape functions, their quadrature
//! and the models on them: linear-elastic (`FemLinearTet10`),
//! corotational (`FemCorotationalTet10`) and St Venant–Kirchhoff
//! (`StvkTet10`).
//!
//! Node order (VTK's quadratic tetra, type 24): corners 0–3, then the
//! mid-edge nodes of edges 01, 12, 02, 03, 13, 23 ([`MID_EDGES`]). Gmsh's
//! 10-node tetrahedron (type 11) lists the last two the other way round;
//! its reader swaps them. The element is isoparametric: a mid-edge node
//! off the straight edge (a tube's wall placed on the true circle) curves
//! the element, and every integral is taken over the curved shape.
//!
//! The shape functions and the quadrature are in
//! [`crate::mesh::tet10_shape`]; the cost of the 14-point rule is paid
//! once, when the linear model's stiffness is integrated.

use std::cell::Cell;

use super::rotated_memory::RotatedMemory;
use super::ForceField;
use super::PronyTerm;
use crate::physics::linalg::BlockCsr;
use crate::physics::material::Lame;
use crate::physics::per_element::PerElement;
use crate::{Mat3, Real, Vec3};

pub use crate::mesh::quadratic::MID_EDGES;
// The element's geometry (shape functions, quadrature) is the mesh's: the
// mesh's validation checks a curved element's Jacobian with it too.
pub use crate::mesh::tet10_shape::{
    gauss_points, quadrature, shape_derivatives, shape_values, volume, Tet10Point, POINTS,
};

/// `k ← k + scale · Σ_e K_e`: each element's 10 × 10 blocks into its slots.
fn scatter(
    slots: &[[[usize; 10]; 10]],
    blocks: &[[[Mat3; 10]; 10]],
    k: &mut BlockCsr,
    scale: Real,
) {
    for (slots, blocks) in slots.iter().zip(blocks) {
        for a in 0..10 {
            for b in 0..10 {
                k.values[slots[a][b]] += blocks[a][b] * scale;
            }
        }
    }
}

/// Block slots of one element's node pairs (as [`super::simplex_slots`]).
fn slots10(pattern: &BlockCsr, t: &[usize; 10]) -> [[usize; 10]; 10] {
    super::simplex_slots(pattern, *t)
}

/// Linear-elastic FEM on 10-node tetrahedra (`fem-linear` on a quadratic
/// mesh): `f = −K (x − X)` with each element's stiffness integrated once
/// at build time.
pub struct FemLinearTet10 {
    rest: Vec<Vec3>,
    elements: Vec<[usize; 10]>,
    /// Each element's 10 × 10 stiffness blocks `K_ab`.
    blocks: Vec<[[Mat3; 10]; 10]>,
    slots: Vec<[[usize; 10]; 10]>,
}

impl FemLinearTet10 {
    /// From rest positions, the 10-node elements (validated: positive
    /// `det J` at every quadrature point), the Lamé pair and the pattern
    /// (which must hold every node pair of every element).
    pub fn new(
        rest: &[Vec3],
        elements: &[[usize; 10]],
        lame: impl Into<PerElement<Lame>>,
        pattern: &BlockCsr,
    ) -> Result<Self, FoldedElement> {
        let blocks = rest_stiffness(rest, elements, &lame.into())?;
        Ok(FemLinearTet10 {
            rest: rest.to_vec(),
            elements: elements.to_vec(),
            blocks,
            slots: elements.iter().map(|t| slots10(pattern, t)).collect(),
        })
    }
}

/// `K_ab = Σ_q w_q (λ g_a g_bᵀ + μ g_b g_aᵀ + μ (g_a · g_b) I)`, the
/// blocks of `∫ ε(u) : C : ε(v)`, with `g = ∇N` at the point.
///
/// An element that folds (`det J ≤ 0` at a quadrature point) has no
/// stiffness: the smallest `det J` is returned instead.
pub fn element_stiffness(p: &[Vec3; 10], lame: Lame) -> Result<[[Mat3; 10]; 10], Real> {
    let mut k = [[Mat3::zeros(); 10]; 10];
    let points = quadrature(p)?;
    for q in &points {
        for a in 0..10 {
            let ga = q.grad[a];
            for b in 0..10 {
                let gb = q.grad[b];
                k[a][b] += (ga * gb.transpose() * lame.lambda
                    + gb * ga.transpose() * lame.mu
                    + Mat3::identity() * (lame.mu * ga.dot(&gb)))
                    * q.weight;
            }
        }
    }
    Ok(k)
}

impl ForceField for FemLinearTet10 {
    fn name(&self) -> &'static str {
        "fem-linear"
    }

    fn energy(&self, x: &[Vec3]) -> Real {
        let mut e = 0.0;
        for (t, k) in self.elements.iter().zip(&self.blocks) {
            let u = t.map(|i| x[i] - self.rest[i]);
            for a in 0..10 {
                for b in 0..10 {
                    e += 0.5 * u[a].dot(&(k[a][b] * u[b]));
                }
            }
        }
        e
    }

    fn add_force(&self, x: &[Vec3], f: &mut [Vec3]) {
        for (t, k) in self.elements.iter().zip(&self.blocks) {
            let u = t.map(|i| x[i] - self.rest[i]);
            for a in 0..10 {
                let mut fa = Vec3::zeros();
                for b in 0..10 {
                    fa -= k[a][b] * u[b];
                }
                f[t[a]] += fa;
            }
        }
    }

    fn add_stiffness(&self, _x: &[Vec3], k: &mut BlockCsr, scale: Real) {
        scatter(&self.slots, &self.blocks, k, scale);
    }

    fn is_linear(&self) -> bool {
        true
    }
}

/// Corotational linear FEM on 10-node tetrahedra (`fem-corotational` on a
/// quadratic mesh): at each quadrature point the rotation `R` is the polar
/// factor of the deformation gradient `F = Σ_a x_a ⊗ ∇N_a`, and the stress
/// is that of [`super::FemCorotational`], `Π = 2 μ (F − R) + λ tr(S − I) R`
/// with `S = Rᵀ F`, whose energy `μ ‖F − R‖² + λ/2 tr(S − I)²` is rotation
/// invariant. The tangent differentiates `R` too (see
/// [`super::FemCorotational`]); `frozen` uses the rest stiffness instead.
pub struct FemCorotationalTet10 {
    elements: Vec<[usize; 10]>,
    points: Vec<[Tet10Point; POINTS]>,
    /// The rest stiffness (the frozen matrix), kept only when frozen.
    rest_blocks: Vec<[[Mat3; 10]; 10]>,
    slots: Vec<[[usize; 10]; 10]>,
    lame: PerElement<Lame>,
    frozen: bool,
    /// A viscoelastic wall's memory, one strain point per quadrature
    /// point (element `e`'s point `q` is `e · POINTS + q`).
    memory: Option<RotatedMemory>,
    /// The first element whose tangent had no inverse this step.
    inverted: Cell<Option<usize>>,
}

impl FemCorotationalTet10 {
    /// The viscoelastic wall of this model (see [`super::FemCorotational::with_prony`]).
    pub fn with_prony(mut self, terms: &[PronyTerm], h: Real) -> Self {
        self.memory = Some(RotatedMemory::new(terms, self.elements.len() * POINTS, h));
        self
    }

    /// As [`FemLinearTet10::new`], with `frozen` for the rest stiffness
    /// in the implicit matrix.
    pub fn new(
        rest: &[Vec3],
        elements: &[[usize; 10]],
        lame: impl Into<PerElement<Lame>>,
        pattern: &BlockCsr,
        frozen: bool,
    ) -> Result<Self, FoldedElement> {
        let lame = lame.into();
        let points = rest_points(rest, elements)?;
        let rest_blocks = if frozen {
            rest_stiffness(rest, elements, &lame)?
        } else {
            Vec::new()
        };
        Ok(FemCorotationalTet10 {
            elements: elements.to_vec(),
            points,
            rest_blocks,
            slots: elements.iter().map(|t| slots10(pattern, t)).collect(),
            lame,
            frozen,
            memory: None,
            inverted: Cell::new(None),
        })
    }

    /// `F`, `R` and `S = Rᵀ F` at quadrature point `q` of positions `p`.
    #[inline]
    fn kinematics(q: &Tet10Point, p: &[Vec3; 10]) -> (Mat3, Mat3, Mat3) {
        let f = deformation_gradient(q, p);
        let r = super::rotation(&f);
        let s = r.transpose() * f;
        (f, r, s)
    }
}

fn skew(w: Vec3) -> Mat3 {
    Mat3::new(0.0, -w.z, w.y, w.z, 0.0, -w.x, -w.y, w.x, 0.0)
}

impl ForceField for FemCorotationalTet10 {
    fn name(&self) -> &'static str {
        "fem-corotational"
    }

    /// With a memory, the step's pseudo-energy (as on linear elements).
    fn energy(&self, x: &[Vec3]) -> Real {
        let (scale, constant) = match &self.memory {
            Some(m) => (m.scale, Some(&m.constant)),
            None => (1.0, None),
        };
        let mut e = 0.0;
        for (el, (t, points)) in self.elements.iter().zip(&self.points).enumerate() {
            let Lame { lambda, mu } = self.lame.at(el);
            let p = t.map(|i| x[i]);
            for (qi, q) in points.iter().enumerate() {
                let (f, r, s) = Self::kinematics(q, &p);
                let tr = s.trace() - 3.0;
                e += q.weight * scale * (mu * (f - r).norm_squared() + 0.5 * lambda * tr * tr);
                if let Some(c) = constant {
                    e += q.weight * c[el * POINTS + qi].component_mul(&f).sum();
                }
            }
        }
        e
    }

    fn add_force(&self, x: &[Vec3], f: &mut [Vec3]) {
        for (el, (t, points)) in self.elements.iter().zip(&self.points).enumerate() {
            let Lame { lambda, mu } = self.lame.at(el);
            let p = t.map(|i| x[i]);
            for (qi, q) in points.iter().enumerate() {
                let (fm, r, s) = Self::kinematics(q, &p);
                let mut pk = (fm - r) * (2.0 * mu) + r * (lambda * (s.trace() - 3.0));
                if let Some(m) = &self.memory {
                    pk = pk * m.scale + m.constant[el * POINTS + qi];
                }
                let pk = pk * q.weight;
                for a in 0..10 {
                    f[t[a]] -= pk * q.grad[a];
                }
            }
        }
    }

    fn add_stiffness(&self, x: &[Vec3], k: &mut BlockCsr, scale: Real) {
        // The memory's constant stress has no tangent.
        let scale = scale * self.memory.as_ref().map_or(1.0, |m| m.scale);
        if self.frozen {
            scatter(&self.slots, &self.rest_blocks, k, scale);
            return;
        }
        let elements = self.elements.iter().zip(&self.points).zip(&self.slots);
        for (el, ((t, points), slots)) in elements.enumerate() {
            let Lame { lambda, mu } = self.lame.at(el);
            let p = t.map(|i| x[i]);
            for q in points {
                let (_, r, s) = Self::kinematics(q, &p);
                let tr_s = s.trace();
                let Some(inv) = (Mat3::identity() * tr_s - s).try_inverse() else {
                    // Inverted or flat at this point: no tangent, and the
                    // step is refused naming the element.
                    self.inverted.set(self.inverted.get().or(Some(el)));
                    continue;
                };
                let v = q.weight * scale;
                for j in 0..10 {
                    let gj = q.grad[j];
                    for c in 0..3 {
                        // dF = e_c ⊗ ∇N_j; g = Rᵀ dF is row c of Rᵀ times ∇N_jᵀ.
                        let rc = r.row(c).transpose();
                        let g = rc * gj.transpose();
                        let w = inv
                            * Vec3::new(
                                g[(2, 1)] - g[(1, 2)],
                                g[(0, 2)] - g[(2, 0)],
                                g[(1, 0)] - g[(0, 1)],
                            );
                        let dr = r * skew(w);
                        let mut df = Mat3::zeros();
                        df.set_row(c, &gj.transpose());
                        let dp = (df - dr) * (2.0 * mu)
                            + r * (lambda * g.trace())
                            + dr * (lambda * (tr_s - 3.0));
                        for i in 0..10 {
                            let col = dp * q.grad[i] * v;
                            let blk = &mut k.values[slots[i][j]];
                            for row in 0..3 {
                                blk[(row, c)] += col[row];
                            }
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
        let Some(m) = self.memory.as_mut() else {
            return;
        };
        for (el, (t, points)) in self.elements.iter().zip(&self.points).enumerate() {
            let p = t.map(|i| x[i]);
            for (qi, q) in points.iter().enumerate() {
                let (_, r, s) = Self::kinematics(q, &p);
                m.advance(el * POINTS + qi, self.lame.at(el), &s, &r);
            }
        }
        m.update_constants();
    }

    fn reset_memory(&mut self) {
        if let Some(m) = &mut self.memory {
            m.reset();
        }
    }
}

/// St Venant–Kirchhoff FEM on 10-node tetrahedra (`fem-stvk` on a
/// quadratic mesh): at each quadrature point the Green strain
/// `E = (FᵀF − I)/2`, `S = λ tr(E) I + 2 μ E`, `Π = F S`, and the tangent
/// block between nodes `i` and `j` (with `a_k = F ∇N_k`)
/// `w [ (∇N_j · S ∇N_i) I + λ a_i a_jᵀ + μ a_j a_iᵀ + μ (∇N_i · ∇N_j) F Fᵀ ]`,
/// as [`super::Stvk`] on linear tetrahedra.
pub struct StvkTet10 {
    elements: Vec<[usize; 10]>,
    points: Vec<[Tet10Point; POINTS]>,
    slots: Vec<[[usize; 10]; 10]>,
    lame: PerElement<Lame>,
}

impl StvkTet10 {
    /// As [`FemLinearTet10::new`].
    pub fn new(
        rest: &[Vec3],
        elements: &[[usize; 10]],
        lame: impl Into<PerElement<Lame>>,
        pattern: &BlockCsr,
    ) -> Result<Self, FoldedElement> {
        Ok(StvkTet10 {
            elements: elements.to_vec(),
            points: rest_points(rest, elements)?,
            slots: elements.iter().map(|t| slots10(pattern, t)).collect(),
            lame: lame.into(),
        })
    }

    /// `F`, the Green strain and the second Piola stress at a point of a
    /// material `lame`.
    #[inline]
    fn stress(lame: Lame, q: &Tet10Point, p: &[Vec3; 10]) -> (Mat3, Mat3, Mat3) {
        let f = deformation_gradient(q, p);
        let e = (f.transpose() * f - Mat3::identity()) * 0.5;
        let s = Mat3::identity() * (lame.lambda * e.trace()) + e * (2.0 * lame.mu);
        (f, e, s)
    }
}

/// A quadratic element that folds at rest: `det J ≤ 0` at one of its
/// quadrature points (a mid-edge node too far off its edge). Mesh
/// validation refuses such a mesh; a field built from one says which
/// element rather than giving it no stiffness.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FoldedElement {
    pub element: usize,
    /// The smallest `det J` over its quadrature points.
    pub det_j: Real,
}

impl std::fmt::Display for FoldedElement {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "quadratic tetrahedron {} folds at rest: det J = {:.3e} at a quadrature point \
             (expected > 0)",
            self.element, self.det_j
        )
    }
}

impl std::error::Error for FoldedElement {}

/// Every element's quadrature points at rest.
fn rest_points(
    rest: &[Vec3],
    elements: &[[usize; 10]],
) -> Result<Vec<[Tet10Point; POINTS]>, FoldedElement> {
    elements
        .iter()
        .enumerate()
        .map(|(element, t)| {
            quadrature(&t.map(|i| rest[i])).map_err(|det_j| FoldedElement { element, det_j })
        })
        .collect()
}

/// Every element's rest stiffness.
fn rest_stiffness(
    rest: &[Vec3],
    elements: &[[usize; 10]],
    lame: &PerElement<Lame>,
) -> Result<Vec<[[Mat3; 10]; 10]>, FoldedElement> {
    elements
        .iter()
        .enumerate()
        .map(|(element, t)| {
            element_stiffness(&t.map(|i| rest[i]), lame.at(element))
                .map_err(|det_j| FoldedElement { element, det_j })
        })
        .collect()
}

/// `F = Σ_a x_a ⊗ ∇N_a` at a point.
#[inline]
fn deformation_gradient(q: &Tet10Point, p: &[Vec3; 10]) -> Mat3 {
    let mut f = Mat3::zeros();
    for a in 0..10 {
        f += p[a] * q.grad[a].transpose();
    }
    f
}

impl ForceField for StvkTet10 {
    fn name(&self) -> &'static str {
        "fem-stvk"
    }

    fn energy(&self, x: &[Vec3]) -> Real {
        let mut total = 0.0;
        for (el, (t, points)) in self.elements.iter().zip(&self.points).enumerate() {
            let lame = self.lame.at(el);
            let p = t.map(|i| x[i]);
            for q in points {
                let (_, e, _) = Self::stress(lame, q, &p);
                total += q.weight * lame.energy_density(&e);
            }
        }
        total
    }

    fn add_force(&self, x: &[Vec3], f: &mut [Vec3]) {
        for (el, (t, points)) in self.elements.iter().zip(&self.points).enumerate() {
            let lame = self.lame.at(el);
            let p = t.map(|i| x[i]);
            for q in points {
                let (fm, _, s) = Self::stress(lame, q, &p);
                let pk = fm * s * q.weight;
                for a in 0..10 {
                    f[t[a]] -= pk * q.grad[a];
                }
            }
        }
    }

    fn add_stiffness(&self, x: &[Vec3], k: &mut BlockCsr, scale: Real) {
        let elements = self.elements.iter().zip(&self.points).zip(&self.slots);
        for (el, ((t, points), slots)) in elements.enumerate() {
            let lame = self.lame.at(el);
            let Lame { lambda, mu } = lame;
            let p = t.map(|i| x[i]);
            for q in points {
                let (fm, _, s) = Self::stress(lame, q, &p);
                let f_ft = fm * fm.transpose();
                let a: [Vec3; 10] = std::array::from_fn(|i| fm * q.grad[i]);
                let sg: [Vec3; 10] = std::array::from_fn(|i| s * q.grad[i]);
                let w = q.weight * scale;
                for i in 0..10 {
                    for j in 0..10 {
                        let blk = Mat3::identity() * q.grad[j].dot(&sg[i])
                            + a[i] * a[j].transpose() * lambda
                            + a[j] * a[i].transpose() * mu
                            + f_ft * (mu * q.grad[i].dot(&q.grad[j]));
                        k.values[slots[i][j]] += blk * w;
                    }
                }
            }
        }
    }

    fn is_linear(&self) -> bool {
        false
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A straight element with its mid-edge nodes at the edges' middles.
    fn straight(c: [Vec3; 4]) -> [Vec3; 10] {
        let mut p = [Vec3::zeros(); 10];
        p[..4].copy_from_slice(&c);
        for (k, [i, j]) in MID_EDGES.iter().enumerate() {
            p[4 + k] = (c[*i] + c[*j]) * 0.5;
        }
        p
    }

    #[test]
    fn shape_functions_are_a_partition_of_unity_and_interpolate_their_nodes() {
        // At node a (barycentric corner or edge middle) N_a = 1, others 0;
        // everywhere Σ N = 1 and Σ ∂N/∂ξ = 0 (to round-off).
        let mut nodes: Vec<[Real; 4]> = (0..4)
            .map(|i| {
                let mut l = [0.0; 4];
                l[i] = 1.0;
                l
            })
            .collect();
        for [i, j] in MID_EDGES {
            let mut l = [0.0; 4];
            l[i] = 0.5;
            l[j] = 0.5;
            nodes.push(l);
        }
        for (a, l) in nodes.iter().enumerate() {
            let n = shape_values(*l);
            for (b, v) in n.iter().enumerate() {
                let want = if a == b { 1.0 } else { 0.0 };
                assert!((v - want).abs() < 1e-14, "N_{b} at node {a} = {v}");
            }
        }
        for (l, _) in gauss_points() {
            assert!((shape_values(l).iter().sum::<Real>() - 1.0).abs() < 1e-14);
            let d: Vec3 = shape_derivatives(l).iter().sum();
            assert!(d.norm() < 1e-13, "{d:?}");
        }
    }

    #[test]
    fn the_rule_integrates_every_polynomial_of_degree_five_exactly() {
        // ∫ L0^a L1^b L2^c L3^d over a tetrahedron of volume V is
        // a! b! c! d! 3! / (a + b + c + d + 3)! · V: the rule must give it
        // to round-off for every a + b + c + d ≤ 5 (and miss at 6).
        let fact = |n: u32| (1..=n).map(|k| k as Real).product::<Real>();
        let mut worst_6: Real = 0.0;
        for a in 0..=6u32 {
            for b in 0..=6 - a {
                for c in 0..=6 - a - b {
                    for d in 0..=6 - a - b - c {
                        let exact =
                            fact(a) * fact(b) * fact(c) * fact(d) * 6.0 / fact(a + b + c + d + 3);
                        let got: Real = gauss_points()
                            .iter()
                            .map(|(l, w)| {
                                w * l[0].powi(a as i32)
                                    * l[1].powi(b as i32)
                                    * l[2].powi(c as i32)
                                    * l[3].powi(d as i32)
                            })
                            .sum();
                        let err = (got - exact).abs() / exact;
                        if a + b + c + d <= 5 {
                            assert!(err < 1e-13, "L^({a},{b},{c},{d}): {got} against {exact}");
                        } else {
                            worst_6 = worst_6.max(err);
                        }
                    }
                }
            }
        }
        assert!(
            worst_6 > 1e-6,
            "degree 6 integrated exactly: not a degree-5 rule?"
        );
    }

    #[test]
    fn a_straight_element_has_its_volume_and_a_rigid_kernel() {
        let c = [
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(2.0, 0.1, 0.0),
            Vec3::new(0.3, 1.5, 0.2),
            Vec3::new(0.1, 0.2, 1.1),
        ];
        let p = straight(c);
        let v = crate::mesh::tet_mesh_volume(&c, [0, 1, 2, 3]);
        assert!((volume(&p) - v).abs() < 1e-14 * v.abs().max(1.0));
        // Rigid motions are in the kernel: translations exactly, and
        // the linearised rotation u = ω × X too.
        let lame = Lame {
            lambda: 2.0,
            mu: 1.0,
        };
        let k = element_stiffness(&p, lame).expect("the element stands");
        let w = Vec3::new(0.3, -0.2, 0.5);
        for u in [p.map(|_| Vec3::new(1.0, 2.0, 3.0)), p.map(|x| w.cross(&x))] {
            for a in 0..10 {
                let f: Vec3 = (0..10).map(|b| k[a][b] * u[b]).sum();
                assert!(f.norm() < 1e-12, "node {a}: {f:?}");
            }
        }
        // Symmetric.
        for a in 0..10 {
            for b in 0..10 {
                assert!((k[a][b] - k[b][a].transpose()).norm() < 1e-12);
            }
        }
    }

    #[test]
    fn an_inverted_element_is_refused() {
        let c = [
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(0.0, 1.0, 0.0),
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(0.0, 0.0, 1.0),
        ];
        assert!(quadrature(&straight(c)).is_err());
    }

    /// The unit tetrahedron's ten nodes, straight, as a one-element mesh's
    /// rest positions, and the pattern over them.
    fn one_element() -> (Vec<Vec3>, [usize; 10], BlockCsr) {
        let c = [Vec3::zeros(), Vec3::x(), Vec3::y(), Vec3::z()];
        let rest = straight(c).to_vec();
        let t: [usize; 10] = std::array::from_fn(|a| a);
        let pairs: Vec<[usize; 2]> = (0..10)
            .flat_map(|a| (a + 1..10).map(move |b| [a, b]))
            .collect();
        (rest, t, BlockCsr::from_edges(10, &pairs))
    }

    #[test]
    fn a_field_built_on_a_folded_element_names_it_instead_of_giving_it_no_stiffness() {
        // Element 1 has its 0–1 mid-edge node pushed past the far corner:
        // det J < 0 at a quadrature point, though its corners stand.
        let (mut rest, t, _) = one_element();
        let mut folded = rest.clone();
        folded[4] = Vec3::new(1.4, 0.0, 0.0);
        let offset = rest.len();
        rest.extend(folded);
        let second: [usize; 10] = t.map(|a| a + offset);
        let pairs: Vec<[usize; 2]> = [t, second]
            .iter()
            .flat_map(|e| (0..10).flat_map(move |a| (a + 1..10).map(move |b| [e[a], e[b]])))
            .collect();
        let pattern = BlockCsr::from_edges(rest.len(), &pairs);
        let lame = Lame {
            lambda: 1.0,
            mu: 1.0,
        };
        let elements = [t, second];
        let linear = FemLinearTet10::new(&rest, &elements, lame, &pattern).err();
        let corotational = FemCorotationalTet10::new(&rest, &elements, lame, &pattern, false).err();
        let stvk = StvkTet10::new(&rest, &elements, lame, &pattern).err();
        for (name, e) in [
            ("linear", linear),
            ("corotational", corotational),
            ("stvk", stvk),
        ] {
            let e = e.unwrap_or_else(|| panic!("{name}: the folded element was accepted"));
            assert_eq!(e.element, 1, "{name}");
            assert!(e.det_j < 0.0, "{name}: {e}");
            assert!(
                e.to_string().contains("quadratic tetrahedron 1 folds"),
                "{e}"
            );
        }
    }

    #[test]
    fn a_corotational_tangent_that_has_no_inverse_names_its_element_until_the_next_step() {
        // Squashed onto a line (F = diag(1, 0, 0)): the stretch S has two
        // zero values, so tr(S) I − S is singular at every point.
        let (rest, t, pattern) = one_element();
        let lame = Lame {
            lambda: 1.0,
            mu: 1.0,
        };
        let mut field = FemCorotationalTet10::new(&rest, &[t], lame, &pattern, false).unwrap();
        let mut k = pattern.clone();
        field.begin_step(1e-3);
        field.add_stiffness(&rest, &mut k, 1.0);
        assert_eq!(field.inverted_element(), None, "at rest the tangent exists");
        let line: Vec<Vec3> = rest.iter().map(|p| Vec3::new(p.x, 0.0, 0.0)).collect();
        field.add_stiffness(&line, &mut k, 1.0);
        assert_eq!(field.inverted_element(), Some(0));
        field.begin_step(1e-3);
        assert_eq!(field.inverted_element(), None, "a new step starts clean");
    }
}
